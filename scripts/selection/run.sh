#!/usr/bin/env bash
# Selectors and selection (BENCHMARKS.md, "Selectors and selection"): the original decoder
# ("before", mode embedding in the initial state only:
# docs/SPEC.md#departures-from-the-paper) against the mode embedding at every step ("after"), each scored with every selection rule on a held-out
# simulated seed and on ../shared/data/av2-real-dev.
#   scripts/selection/run.sh [OUT_DIR] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-selection-out}
steps=${2:-400}
bin=target/release/jalmtp
real=../shared/data/av2-real-dev
cargo build --release -p jalmtp-cli
mkdir -p "$out"
[ -d "$out/train" ] || $bin simulate --out "$out/train" --scenarios 3000 --seed 1
[ -d "$out/val" ] || $bin simulate --out "$out/val" --scenarios 300 --seed 2
[ -d "$out/test" ] || $bin simulate --out "$out/test" --scenarios 300 --seed 3
echo '{"model": {"mode_input": false, "traj_selector_detach": false}}' > "$out/before.json"
echo '{"model": {}}' > "$out/after.json"
for m in before after; do
  [ -d "$out/run-$m" ] || $bin train --data "$out/train" --val "$out/val" --out "$out/run-$m" \
    --config "$out/$m.json" --max-steps "$steps" --minutes 120 --threads 1 &
done
wait
for m in cv lane-cv; do
  $bin predict --model $m --data "$out/test" --out "$out/test-$m.jsonl"
  $bin predict --model $m --data $real --out "$out/real-$m.jsonl"
done
$bin predict --model nn --train "$out/train" --data "$out/test" --out "$out/test-nn.jsonl"
$bin predict --model nn --train $real --nn-exclude-same-track --data $real --out "$out/real-nn.jsonl"
for m in before after; do
  for sel in top-k lane-first nms lane-first-nms; do
    $bin predict --model "$out/run-$m" --selection $sel --data "$out/test" --out "$out/test-$m-$sel.jsonl"
    $bin predict --model "$out/run-$m" --selection $sel --data $real --out "$out/real-$m-$sel.jsonl"
  done
done
for f in "$out"/test-*.jsonl; do echo "== $f"; $bin eval --data "$out/test" --predictions "$f"; done | tee "$out/results-test.txt"
for f in "$out"/real-*.jsonl; do echo "== $f"; $bin eval --data $real --predictions "$f"; done | tee "$out/results-real.txt"
