#!/usr/bin/env bash
# Real roads (README "Training on real data", BENCHMARKS.md "Real roads"): the
# simulator-only model and four ways to fine-tune it, each fine-tuned on one real log, its
# checkpoint chosen on that log's later windows, and scored on the other log (never trained
# or chosen on), both ways round; also on simulated scenes (the default preset, and on
# av2-real-dev's map as the stand-in for a city without labels).
#   scripts/real/roads.sh [OUT_DIR] [SEED] [BIN] [STEPS]
# Resumable: a step whose output exists is skipped. One seed takes about 25 min of
# pre-training and 8 x 3 min of fine-tuning on 2 idle cores.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-roads-out}
seed=${2:-1}
bin=${3:-target/release/jalmtp}
steps=${4:-1200}
data=../shared/data
A=$data/av2-real-dev
B=$data/av2-real-train
mkdir -p "$out"

# Each log split by time: early windows to fine-tune on, late ones to choose the checkpoint.
split() { # LOG LAST_TRAIN_WINDOW NAME
  [ -d "$out/$3-train" ] && return
  mkdir -p "$out/$3-train" "$out/$3-val"
  for d in "$1"/*/; do
    id=$(basename "$d"); w=$(echo "$id" | cut -d- -f2)
    if [ "$((10#$w))" -le "$2" ]; then dst=train; else dst=val; fi
    ln -s "$(realpath "$d")" "$out/$3-$dst/$id"
  done
}
split "$B" 80 B
split "$A" 70 A
sim() { [ -d "$out/$1" ] || $bin simulate --out "$out/$1" "${@:2}" --quiet; }
sim sim-train --scenarios 3000 --seed 1
sim sim-val --scenarios 300 --seed 2
sim sim-test --scenarios 300 --seed 3
sim sim-devmap --scenarios 300 --seed 13 --map "$(ls "$A"/*/log_map_archive_*.json | head -1)"

pre="$out/pre-s$seed"
[ -f "$pre/best/config.json" ] || $bin train --data "$out/sim-train" --val "$out/sim-val" \
  --out "$pre" --max-steps "$steps" --minutes 600 --seed "$seed" $( [ -d "$pre" ] && echo --resume )
echo '{"training": {"lr": 0.0003, "batch_size": 16}}' > "$out/ft.json"

# FOLD (the log fine-tuned on), METHOD, extra train flags
finetune() {
  local r="$pre-$1-$2"
  [ -f "$r/best/config.json" ] || $bin train --init "$pre" --config "$out/ft.json" \
    --val "$out/$1-val" --out "$r" --max-steps 150 --minutes 60 --seed "$seed" "${@:3}"
}
for f in A B; do
  finetune $f real --data "$out/$f-train"
  finetune $f mix --data "$out/sim-train" --data "$out/$f-train" --data-shares 1,1
  finetune $f wise0.5 --data "$out/$f-train" --interpolate 0.5
  finetune $f wise0.3 --data "$out/$f-train" --interpolate 0.3
done

score() { # MODEL DATA NAME: predictions and the eval JSON (with the speed and manoeuvre splits)
  local p="$out/scores/$3"
  [ -f "$p.json" ] && return
  $bin predict --model "$1" --data "$2" --out "$p.jsonl" "${@:4}" > /dev/null
  $bin eval --data "$2" --predictions "$p.jsonl" --by speed --by manoeuvre --json > "$p.json"
}
mkdir -p "$out/scores"
for m in cv lane-cv; do score $m "$A" $m-on-A; score $m "$B" $m-on-B; done
for t in A B sim-test sim-devmap; do
  d=$out/$t; [ $t = A ] && d=$A; [ $t = B ] && d=$B
  score "$pre" "$d" "pre-s$seed-on-$t" --selection k-medians
done
for f in A B; do
  other=B; [ $f = B ] && other=A
  for m in real mix wise0.5 wise0.3; do
    r="$pre-$f-$m"; n=$(basename "$r")
    score "$r" "${!other}" "$n-on-$other"
    score "$r" "$out/sim-test" "$n-on-sim-test"
    score "$r" "$out/sim-devmap" "$n-on-sim-devmap"
  done
done
python3 - "$out/scores" <<'PY'
import json, pathlib, sys
print("| run | minFDE1 | minFDE6 | MR6 | brier-minFDE6 |\n| --- | --: | --: | --: | --: |")
for p in sorted(pathlib.Path(sys.argv[1]).glob("*.json")):
    r = json.loads(p.read_text()); rows = {(x["k"], x["horizon_steps"]): x for x in r["rows"]}
    h = max(h for _, h in rows); a, b = rows[(1, h)], rows[(6, h)]
    print(f"| {p.stem} | {a['minFDE']:.3f} | {b['minFDE']:.3f} | {b['MR']:.3f} | {b['brier-minFDE']:.3f} |")
PY
