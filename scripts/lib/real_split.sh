# Sourced by the real-data scripts (rebuild.sh, budget_curve.sh, recipe.sh, recipe_lanegcn.sh).
# split_real_train SRC DST: av2-real-train split by time, as every fine-tuning here uses it:
# SRC's scenario folders of windows 000-080 linked into DST/ft-train (to train on), those of
# windows 090-100 into DST/ft-val (to choose the checkpoint on). Nothing is done when
# DST/ft-train exists.
split_real_train() {
  local src=$1 dst=$2 d id w part
  [ -d "$dst/ft-train" ] && return 0
  mkdir -p "$dst/ft-train.tmp" "$dst/ft-val"
  for d in "$src"/*/; do
    id=$(basename "$d"); w=$(echo "$id" | cut -d- -f2)
    if [ "$((10#$w))" -le 80 ]; then part=ft-train.tmp; else part=ft-val; fi
    ln -sfn "$(realpath "$d")" "$dst/$part/$id"
  done
  mv "$dst/ft-train.tmp" "$dst/ft-train"
}
