#!/usr/bin/env bash
# The pre-training budget curves of the pretrained weights (BENCHMARKS.md "Pretrained weights:
# the pre-training budget"): real-data error against pre-training steps (400, 1,200, 3,600,
# 10,000) and simulated set size (3,000, 10,000, 30,000 scenes; both presets together), each
# point followed by the shipped recipe's fine-tuning (rebuild.sh steps 3-4: 150 steps on
# av2-real-train windows 000-080, chosen on 090-100, --interpolate 0.3), scored on av2-real-dev,
# av2-real-train and 300 simulated test scenes (seed 3).
#   scripts/pretrained/budget_curve.sh [OUT_DIR] [BIN]
# Longer budgets extend the shorter run of the same seed with --resume: the default schedule
# halves the rate every 10 epochs whatever --max-steps is, so step N of a longer run is the
# N-step run (except that the N-step run also validates at its last, partial, epoch).
# Resumable: rerun after a kill and every unfinished stage resumes bit-exactly. Many hours on
# 2 cores (1,200 steps take about 25 min there); `OUT_DIR/scores/NAME.txt` has each point.
set -uo pipefail
cd "$(dirname "$0")/../.."
source scripts/lib/real_split.sh
out=${1:-budget-curve}
bin=$(realpath "${2:-target/release/jalmtp}")
data=$(realpath ../shared/data)
mkdir -p "$out/runs" "$out/logs" "$out/scores"
cd "$out"
echo '{"training": {"lr": 0.0003, "batch_size": 16}}' > ft.json
log() { echo "$(date -u +%H:%M:%S) $*"; }
sim() { # NAME N SEED [args]
  [ -f "$1.done" ] && return; rm -rf "$1"
  $bin simulate --out "$1" --scenarios "$2" --seed "$3" "${@:4}" --quiet && touch "$1.done"; }
pre() { # NAME STEPS SEED FROM(or -) DATA...
  local n=$1 steps=$2 seed=$3 from=$4; shift 4; local args=(); for d in "$@"; do args+=(--data "$d"); done
  [ -f "runs/$n.done" ] && return
  if [ ! -d "runs/$n" ] && [ "$from" != - ]; then cp -a "$from" "runs/$n"; fi
  local r=; [ -d "runs/$n" ] && r=--resume
  log "pre-train $n"
  $bin train "${args[@]}" --val sim-val --out "runs/$n" --max-steps "$steps" --minutes 6000 \
    --seed "$seed" --parts 2 $r > "logs/$n.log" 2>&1 && touch "runs/$n.done"; }
ft() { # PRE SEED
  local n=$1-ft; [ -f "runs/$n.done" ] && return; rm -rf "runs/$n"
  log "fine-tune $n"
  $bin train --init "runs/$1" --config ft.json --data ft-train --val ft-val --out "runs/$n" \
    --max-steps 150 --minutes 6000 --seed "$2" --parts 2 --interpolate 0.3 > "logs/$n.log" 2>&1 \
    && touch "runs/$n.done"; }
score() { # NAME [MODEL, default runs/NAME]: one line per test set
  local o=scores/$1.txt m=${2:-runs/$1}; [ -s "$o" ] && return; : > "$o.tmp"
  for t in A:$data/av2-real-dev B:$data/av2-real-train S:sim-test; do
    local k=${t%%:*} ds=${t#*:}
    $bin predict --model "$m" --data "$ds" --out "logs/$1-$k.jsonl" > /dev/null 2>&1 \
      || { echo "$k predict failed" >> "$o.tmp"; continue; }
    $bin eval --data "$ds" --predictions "logs/$1-$k.jsonl" --json 2>/dev/null | python3 -c "
import json,sys; r=json.load(sys.stdin); rows={(x['k'],x['horizon_steps']):x for x in r['rows']}; H=max(h for _,h in rows)
a=rows[(1,H)]; b=rows[(6,H)]; c=r.get('calibration') or {}
print('$k', f\"minFDE1 {a['minFDE']:.3f} minADE1 {a['minADE']:.3f} minFDE6 {b['minFDE']:.3f} MR6 {b['MR']:.3f} brier6 {b['brier-minFDE']:.3f} ece {c.get('ece',float('nan')):.3f} n {r['num_scenarios']}\")" >> "$o.tmp"
  done; mv "$o.tmp" "$o"; }
point() { ft "$1" "$2"; score "$1"; score "$1-ft"; }
split_real_train "$data/av2-real-train" .
sim sim-3k 3000 1; sim sim-val 300 2; sim sim-test 300 3
# The baselines on the same test sets (no training).
score base-cv cv; score base-lane-cv lane-cv
for seed in 2 1; do
  pre s$seed-1200 1200 $seed - sim-3k; point s$seed-1200 $seed
  pre s$seed-400 400 $seed - sim-3k; point s$seed-400 $seed
  pre s$seed-3600 3600 $seed runs/s$seed-1200 sim-3k; point s$seed-3600 $seed
done
sim sim-10k 10000 1; pre s2-1200-10k 1200 2 - sim-10k; point s2-1200-10k 2
sim sim-av2-3k 3000 11 --preset av2; pre s2-1200-both 1200 2 - sim-3k sim-av2-3k; point s2-1200-both 2
sim sim-30k 30000 1; pre s2-1200-30k 1200 2 - sim-30k; point s2-1200-30k 2
for seed in 2 1; do pre s$seed-10000 10000 $seed runs/s$seed-3600 sim-3k; point s$seed-10000 $seed; done
log "all points done: $out/scores"
