# Sourced by the real-data scripts (rebuild.sh, budget_curve.sh, recipe.sh, recipe_lanegcn.sh,
# recipe_av2.sh). split_real_train SRC DST [LAST=80]: a real log split by time, as every
# fine-tuning here uses it: SRC's scenario folders of windows 000-LAST linked into DST/ft-train
# (to train on), the later windows into DST/ft-val (to choose the checkpoint on). Nothing is
# done when DST/ft-train exists; an interrupted split is redone.
split_real_train() {
  local src=$1 dst=$2 last=${3:-80} d id w part
  [ -d "$dst/ft-train" ] && return 0
  rm -rf "$dst/ft-train.tmp" "$dst/ft-val"
  mkdir -p "$dst/ft-train.tmp" "$dst/ft-val"
  for d in "$src"/*/; do
    id=$(basename "$d"); w=$(echo "$id" | cut -d- -f2)
    if [ "$((10#$w))" -le "$last" ]; then part=ft-train.tmp; else part=ft-val; fi
    ln -s "$(realpath "$d")" "$dst/$part/$id"
  done
  mv "$dst/ft-train.tmp" "$dst/ft-train"
}
