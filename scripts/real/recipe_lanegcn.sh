#!/usr/bin/env bash
# LaneGCN through the real-data recipe of recipe.sh (BENCHMARKS.md "LaneGCN"): the
# CPU preset pre-trained on the simulator's default preset, then fine-tuned on av2-real-train,
# scored on av2-real-dev (another log, never trained or chosen on) and on the simulated test
# seed -- the same data, steps, fine-tuning config and seeds as JAL-MTP's recipe.
#   scripts/real/recipe_lanegcn.sh [OUT_DIR] [STEPS] [BIN] [SEED]
# OUT_DIR may be recipe.sh's (its simulated sets and av2-real-train split are reused).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-recipe-out}
steps=${2:-1200}
bin=${3:-target/release/jalmtp}
seed=${4:-0}
real=../shared/data/av2-real-dev
realtrain=../shared/data/av2-real-train
mkdir -p "$out"
source scripts/lib/real_split.sh
split_real_train "$realtrain" "$out"
p=default
[ -d "$out/sim-$p-train" ] || $bin simulate --preset $p --out "$out/sim-$p-train" --scenarios 3000 --seed 1
[ -d "$out/sim-$p-val" ] || $bin simulate --preset $p --out "$out/sim-$p-val" --scenarios 300 --seed 2
[ -d "$out/sim-$p-test" ] || $bin simulate --preset $p --out "$out/sim-$p-test" --scenarios 300 --seed 3
echo '{"training": {"lr": 0.0003, "batch_size": 16}}' > "$out/ft.json"
r="$out/lanegcn-s$seed"
if [ ! -f "$r/best/config.json" ]; then
  resume=""; [ -f "$r/config.json" ] && resume="--resume"
  $bin train --model lanegcn-cpu --data "$out/sim-$p-train" --val "$out/sim-$p-val" \
    --out "$r" --max-steps "$steps" --minutes 600 --seed "$seed" $resume
fi
if [ ! -f "$r-ft/best/config.json" ]; then
  rm -rf "$r-ft"
  $bin train --init "$r" --data "$out/ft-train" --val "$out/ft-val" --out "$r-ft" \
    --config "$out/ft.json" --max-steps 150 --minutes 120 --seed "$seed"
fi
for m in "$r" "$r-ft"; do
  n=$(basename "$m")
  $bin predict --model "$m" --data $real --out "$out/real-$n.jsonl"
  $bin predict --model "$m" --data "$out/sim-$p-test" --out "$out/sim-$p-test-$n.jsonl"
  echo "== real $n"; $bin eval --data $real --predictions "$out/real-$n.jsonl"
  echo "== sim $n"; $bin eval --data "$out/sim-$p-test" --predictions "$out/sim-$p-test-$n.jsonl"
done | tee "$out/results-lanegcn-s$seed.txt"
