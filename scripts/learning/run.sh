#!/usr/bin/env bash
# Learning benchmark (BENCHMARKS.md, "The JAL-MTP network: learning"): JAL-MTP against the paper's GRU ED baseline and the
# lane-following baseline, trained for the same wall-clock budget on simulated data (seed 10).
# The best checkpoint is picked on a validation set (seed 11) and scored on a held-out test set
# (seed 12); each seed generates other procedural maps.
#
#   scripts/learning/run.sh [OUT_DIR] [MINUTES] [TRAIN_SCENARIOS]
#
# The two networks train side by side, one thread each, so background load hits both alike.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-learning-out}
minutes=${2:-25}
n_train=${3:-3000}
bin=target/release/jalmtp
cargo build --release -p jalmtp-cli
mkdir -p "$out"
[ -d "$out/train" ] || $bin simulate --out "$out/train" --scenarios "$n_train" --seed 10 --quiet
[ -d "$out/val" ] || $bin simulate --out "$out/val" --scenarios 300 --seed 11 --quiet
[ -d "$out/test" ] || $bin simulate --out "$out/test" --scenarios 300 --seed 12 --quiet
for m in jalmtp gru_ed; do
  RUST_LOG=warn /usr/bin/time -v -o "$out/$m.time" $bin train --data "$out/train" --val "$out/val" \
    --out "$out/run-$m" --config "scripts/learning/$m.json" --minutes "$minutes" --threads 1 \
    > "$out/$m.log" 2>&1 &
done
wait
for m in jalmtp gru_ed; do
  $bin predict --model "$out/run-$m" --data "$out/test" --out "$out/test-$m.jsonl"
done
$bin predict --model lane-cv --data "$out/test" --out "$out/test-lane-cv.jsonl"
$bin predict --model cv --data "$out/test" --out "$out/test-cv.jsonl"
for m in jalmtp gru_ed lane-cv cv; do
  echo "== $m"
  $bin eval --data "$out/test" --predictions "$out/test-$m.jsonl"
done | tee "$out/results.txt"
for m in jalmtp gru_ed; do
  echo "$m: $(grep -E 'Maximum resident' "$out/$m.time")"
done | tee -a "$out/results.txt"
$bin plot --horizon "$out"/test-{jalmtp,gru_ed,lane-cv,cv}.jsonl --data "$out/test" --out "$out/plots"
