#!/usr/bin/env bash
# Real data at the Argoverse 2 protocol (BENCHMARKS.md "Real data at the Argoverse 2
# protocol"): pre-train on the simulator at --protocol av2, fine-tune on av2-real-train-11s,
# score on av2-real-dev-11s (another log; 5 s observed, 6 s forecast) beside cv, lane-cv and
# nn, one seed per call:
#   scripts/real/recipe_av2.sh [OUT_DIR] [STEPS] [BIN] [SEED]
# then `python3 scripts/real/summarise_av2.py OUT_DIR` for the table over seeds.
#
# The shape of the Argoverse 1 recipe (scripts/real/recipe.sh). Every choice of the recipe is
# one variable here, settable from the environment, so a new fine-tuning option is one edit:
#   PRESET     the simulator's traffic for pre-training: default | av2            [default]
#   SIM_TRAIN  simulated training scenarios (seed 1; 300 validation ones, seed 2) [3000]
#   PRE_CONFIG the pre-training's run config (e.g. '{"model": {"hidden": 32}}') [{}: docs/SPEC.md's defaults]
#   FT_STEPS   fine-tuning steps                                                  [150]
#   FT_CONFIG  the fine-tuning's run config, merged over the pre-trained run's
#              [{"training": {"lr": 0.0003, "batch_size": 16}}]
#   FT_FLAGS   more `jalmtp train` flags for the fine-tuning, e.g. "--data OUT/sim-default-train"
#              to mix simulated scenes into it                                   []
#   TAG        names this variant's runs (run-PRESET-TAG-sS), so variants share the data [ft]
# Resumable: finished steps are skipped (a `.done` marker per run, simulated folders written
# under a temporary name), an interrupted training run continues with --resume.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-recipe-av2-out}
steps=${2:-1200}
bin=${3:-target/release/jalmtp}
seed=${4:-0}
preset=${PRESET:-default}
sim_train=${SIM_TRAIN:-3000}
pre_config=${PRE_CONFIG:-'{}'}
ft_steps=${FT_STEPS:-150}
ft_config=${FT_CONFIG:-'{"training": {"lr": 0.0003, "batch_size": 16}}'}
ft_flags=${FT_FLAGS:-}
tag=${TAG:-ft}
sfx="-s$seed"
real=../shared/data/av2-real-dev-11s
realtrain=../shared/data/av2-real-train-11s
av2="--protocol av2"
mkdir -p "$out/eval"

# av2-real-train-11s split by time: windows 000-030 to train on, 040 to choose the epoch.
source scripts/lib/real_split.sh
split_real_train "$realtrain" "$out" 30

simulate() { # NAME SCENARIOS SEED
  [ -d "$out/$1" ] && return
  rm -rf "$out/$1.tmp"
  $bin simulate $av2 --preset "$preset" --out "$out/$1.tmp" --scenarios "$2" --seed "$3" --quiet
  mv "$out/$1.tmp" "$out/$1"
}
simulate "sim-$preset-train" "$sim_train" 1
simulate "sim-$preset-val" 300 2

train() { # RUN FLAGS...
  local r=$1; shift
  [ -f "$r.done" ] && return
  local resume=""
  if [ -f "$r/config.json" ]; then
    # A fine-tuning run (--init, which --resume does not take) is short: it starts again.
    if printf '%s\n' "$@" | grep -qx -- --init; then rm -rf "$r"; else resume="--resume"; fi
  fi
  $bin train $av2 --out "$r" --seed "$seed" $resume "$@"
  touch "$r.done"
}
pre="$out/run-$preset$sfx"
# One config file per seed: seeds run side by side.
echo "$pre_config" > "$out/pre$sfx.json"
train "$pre" --config "$out/pre$sfx.json" --data "$out/sim-$preset-train" \
  --val "$out/sim-$preset-val" --max-steps "$steps" --minutes 600
echo "$ft_config" > "$out/$tag$sfx.json"
# shellcheck disable=SC2086 # FT_FLAGS is a list of flags
train "$pre-$tag" --init "$pre" --config "$out/$tag$sfx.json" --data "$out/ft-train" \
  --val "$out/ft-val" --max-steps "$ft_steps" --minutes 120 $ft_flags

score() { # NAME MODEL [FLAGS...]
  local name=$1 model=$2; shift 2
  local f="$out/eval/real-$name.jsonl"
  [ -f "$out/eval/real-$name.json" ] && return
  $bin predict $av2 --model "$model" --data "$real" --out "$f" "$@"
  # Seeds may run side by side and score the baselines at once: a temporary file per process.
  $bin eval $av2 --data "$real" --predictions "$f" --json > "$out/eval/real-$name.json.$$"
  mv "$out/eval/real-$name.json.$$" "$out/eval/real-$name.json"
}
score cv cv
score lane-cv lane-cv
score nn nn --train "$realtrain"
score "$preset$sfx" "$pre"
score "$preset-$tag$sfx" "$pre-$tag"
