#!/usr/bin/env bash
# The GPU and 16-core rows of BENCHMARKS.md ("Devices, cores and a 50,000-scenario set"), in one
# short call on a machine with one NVIDIA GPU and 16 cores and no network (at most 550 s of
# steps, each with its own limit; give the call a 600 s timeout):
#   1. jalmtp on the GPU through wgpu (Vulkan: NVIDIA's driver), B = 32 and B = 128;
#   2. jalmtp on 1, 2, 4, 8 and 16 cores (`bench model --threads 16`: the scaling table);
#   3. the PyTorch reference implementation of docs/SPEC.md's network (../shared/peers/, outside
#      the repository) on the same GPU (CUDA) and on 1 and 16 threads.
#
# Prepare on the CPU machine (the GPU machine has no cargo and no network; CUDA does not build,
# README "Training on a GPU", so the GPU runs the wgpu backend):
#   cargo build --release -p jalmtp-cli --features wgpu
#   mkdir -p target/gpu && strip -o target/gpu/jalmtp target/release/jalmtp     # must fit the 64 MiB carried
# then carry target/gpu (and the Vulkan loader packages, if the machine lacks libvulkan: unpack
# every .deb of a folder given as VULKAN_DEBS with `dpkg -x`), and run there, in the repository
# root with ../shared beside it:
#   bash scripts/gpu/bench.sh [BIN] [OUT]        # BIN: target/gpu/jalmtp, OUT: $OUT or gpu-bench
# Every step has its own time limit, so one that hangs costs its limit, not the whole call.
set -uo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/gpu/jalmtp}
OUT=${2:-${OUT:-gpu-bench}}
PEER=../shared/peers/pytorch_twin.py
mkdir -p "$OUT"

if [ -n "${VULKAN_DEBS:-}" ]; then
  for f in "$VULKAN_DEBS"/*.deb; do dpkg -x "$f" /; done
  ldconfig
fi
# NVIDIA's Vulkan ICD where the driver lives outside the loader's search path.
for icd in /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json /usr/share/vulkan/icd.d/nvidia_icd.json; do
  if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ]; then export VK_DRIVER_FILES="$icd"; fi
done

{
  date -u
  nproc
  nvidia-smi -L || true
  "$BIN" --version || true
  python3 -c 'import torch; print("torch", torch.__version__, torch.cuda.get_device_name(0))' || true
} > "$OUT/machine.txt" 2>&1

step() { # NAME SECONDS COMMAND...: runs COMMAND with a time limit, output to OUT/NAME.txt
  local name=$1 limit=$2
  shift 2
  echo "== $name" >&2
  timeout "$limit" "$@" > "$OUT/$name.txt" 2>&1
  echo "rc $?" >> "$OUT/$name.txt"
  tail -n 15 "$OUT/$name.txt" >&2
}

# 1. jalmtp on the GPU (the first call compiles the kernels: warm-up is inside the medians' run).
step jalmtp-wgpu-b32 100 "$BIN" bench model --device wgpu --batch 32 --reps 20 --train-steps 10
step jalmtp-wgpu-b128 70 "$BIN" bench model --device wgpu --batch 128 --reps 9 --train-steps 5
# 2. jalmtp on the cores: one process per thread count, one batch part per thread.
step jalmtp-cpu-scaling 140 "$BIN" bench model --threads 16 --reps 10 --train-steps 3
# 3. The PyTorch peer on the same hardware.
step peer-cuda 80 python3 "$PEER" speed --device cuda
step peer-cpu-1 90 python3 "$PEER" speed --threads 1
step peer-cpu-16 70 python3 "$PEER" speed --threads 16
echo "results in $OUT" >&2
