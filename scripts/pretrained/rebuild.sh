#!/usr/bin/env bash
# Rebuilds the pretrained weights from nothing, with the README's real-data recipe, and
# compares their SHA-256 with the committed ones (docs/MODEL_CARD.md):
#   1. simulate 3,000 + 300 default-preset scenes (seeds 1, 2);
#   2. pre-train 3,600 steps (seed 2, 2 batch parts: the weights depend on the parts, never
#      on the thread count); 3,600 is where the budget curves flatten (BENCHMARKS.md,
#      "Pretrained weights: the pre-training budget");
#   3. fine-tune on av2-real-train's windows 000-080, choosing the checkpoint on its windows
#      090-100, lr 3e-4, batch 16, 150 steps, then --interpolate 0.3;
#   4. sha256 of best/model.safetensors against the committed manifest.
# av2-real-dev is never trained or chosen on: it is the held-out score.
#   scripts/pretrained/rebuild.sh [OUT_DIR] [BIN] [STEPS]
# STEPS other than 3600 is another budget of the same pipeline (its hash is not the shipped one).
# About 15 min on 2 idle cores. Resumable: a finished step is skipped.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-pretrained-rebuild}
bin=${2:-target/release/jalmtp}
steps=${3:-3600}
real=../shared/data/av2-real-train
mkdir -p "$out"
[ -d "$out/sim-train" ] || $bin simulate --out "$out/sim-train" --scenarios 3000 --seed 1 --quiet
[ -d "$out/sim-val" ] || $bin simulate --out "$out/sim-val" --scenarios 300 --seed 2 --quiet
source scripts/lib/real_split.sh
split_real_train "$real" "$out"
pre="$out/pre"
if [ ! -f "$pre/best/config.json" ] || [ ! -f "$out/pre.done" ]; then
  resume=""; [ -d "$pre" ] && resume=--resume
  $bin train --data "$out/sim-train" --val "$out/sim-val" --out "$pre" --max-steps "$steps" \
    --minutes 6000 --seed 2 --parts 2 $resume
  touch "$out/pre.done"
fi
echo '{"training": {"lr": 0.0003, "batch_size": 16}}' > "$out/ft.json"
ft="$out/ft"
if [ ! -f "$out/ft.done" ]; then
  rm -rf "$ft"
  $bin train --init "$pre" --config "$out/ft.json" --data "$out/ft-train" --val "$out/ft-val" \
    --out "$ft" --max-steps 150 --minutes 6000 --seed 2 --parts 2 --interpolate 0.3
  touch "$out/ft.done"
fi
got=$(sha256sum "$ft/best/model.safetensors" | cut -d' ' -f1)
echo "rebuilt: $ft/best/model.safetensors sha256 $got"
want_file=crates/jalmtp-model/pretrained/av1/manifest.json
if [ -f "$want_file" ] && [ "$steps" = 3600 ]; then
  want=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['files']['model.safetensors']['sha256'])" "$want_file")
  if [ "$got" = "$want" ]; then echo "matches the committed weights ($want_file)"; else
    echo "DIFFERS from the committed weights: $want ($want_file)"; exit 1; fi
fi
