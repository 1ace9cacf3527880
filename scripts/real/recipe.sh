#!/usr/bin/env bash
# Training on real data (BENCHMARKS.md "Real data: sim-trained, then fine-tuned"): the simulator's default and
# `av2` presets, each alone and then fine-tuned on av2-real-train, scored on av2-real-dev
# (another log, never trained or chosen on) beside cv, lane-cv and nn.
#   scripts/real/recipe.sh [OUT_DIR] [STEPS] [BIN] [SEED]
# SEED (default 0) seeds the training runs (initialisation and shuffles); the data are the same
# for every seed, the runs and predictions of seed S > 0 carry the suffix `-sS`.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-recipe-out}
steps=${2:-400}
bin=${3:-target/release/jalmtp}
seed=${4:-0}
sfx=""; [ "$seed" = 0 ] || sfx="-s$seed"
real=../shared/data/av2-real-dev
realtrain=../shared/data/av2-real-train
mkdir -p "$out"
source scripts/lib/real_split.sh
split_real_train "$realtrain" "$out"
for p in default av2; do
  [ -d "$out/sim-$p-train" ] || $bin simulate --preset $p --out "$out/sim-$p-train" --scenarios 3000 --seed 1
  [ -d "$out/sim-$p-val" ] || $bin simulate --preset $p --out "$out/sim-$p-val" --scenarios 300 --seed 2
  [ -d "$out/sim-$p-test" ] || $bin simulate --preset $p --out "$out/sim-$p-test" --scenarios 300 --seed 3
done
echo '{"training": {"lr": 0.0003, "batch_size": 16}}' > "$out/ft.json"
for p in default av2; do
  r="$out/run-$p$sfx"
  [ -f "$r/best/config.json" ] || $bin train --data "$out/sim-$p-train" --val "$out/sim-$p-val" \
    --out "$r" --max-steps "$steps" --minutes 120 --seed "$seed"
  [ -f "$r-ft/best/config.json" ] || $bin train --init "$r" --data "$out/ft-train" \
    --val "$out/ft-val" --out "$r-ft" --config "$out/ft.json" --max-steps 150 --minutes 60 --seed "$seed"
done
for m in cv lane-cv; do
  $bin predict --model $m --data $real --out "$out/real-$m.jsonl"
  for p in default av2; do
    $bin predict --model $m --data "$out/sim-$p-test" --out "$out/sim-$p-test-$m.jsonl"
  done
done
$bin predict --model nn --train $realtrain --data $real --out "$out/real-nn.jsonl"
for r in default default-ft av2 av2-ft; do
  r=${r/default/default$sfx}; r=${r/av2/av2$sfx}
  $bin predict --model "$out/run-$r" --data $real --out "$out/real-$r.jsonl"
  for p in default av2; do
    $bin predict --model "$out/run-$r" --data "$out/sim-$p-test" --out "$out/sim-$p-test-$r.jsonl"
  done
done
for f in "$out"/real-*.jsonl; do echo "== $f"; $bin eval --data $real --predictions "$f"; done | tee "$out/results-real.txt"
for p in default av2; do
  for f in "$out"/sim-$p-test-*.jsonl; do echo "== $f"; $bin eval --data "$out/sim-$p-test" --predictions "$f"; done
done | tee "$out/results-sim.txt"
