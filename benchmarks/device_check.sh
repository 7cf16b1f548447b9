#!/usr/bin/env bash
# The GPU checks in one go (under 8 minutes on one GPU): the CUDA tests, the device benchmark
# (the learner on each device), then the MuJoCo Warp stepper on the GPU against the C stepper
# (24 envs: one run's; 1,584: a paper study's 66 runs x 24, issue 27) and a batched study's
# joint collection, each JSON in $OUT (or
# benchmarks/results/). The Warp part needs the warp extra in the venv (make warp). Run from the repository root
# with a CUDA torch installed (docs/training.md#gpu). Without CUDA the tests skip with their
# reason and the benchmark writes the CPU row only.
set -euo pipefail
PY=${PY:-.venv/bin/python}
OUT=${OUT:-benchmarks/results}
mkdir -p "$OUT"
"$PY" -c 'import torch; print("torch", torch.__version__, "cuda", torch.version.cuda, "devices", torch.cuda.device_count())'
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>/dev/null || echo "nvidia-smi: not here"
timeout 150 "$PY" -m pytest -q -p no:cacheprovider tests/training/test_device.py -rs
timeout 150 "$PY" benchmarks/bench_device.py --cycles 3 --reps 20 --out "$OUT/device.json"
if "$PY" -c 'import mujoco_warp, warp, sys; sys.exit(0 if warp.is_cuda_available() else 1)' 2>/dev/null; then
  timeout 120 "$PY" -m pytest -q -p no:cacheprovider tests/envs/test_warp_stepper.py -rs
  timeout 180 "$PY" benchmarks/bench_warp_stepper.py --devices cpu cuda --device-path --n-envs 24 1584 --steps 5 --rounds 3 \
    --out "$OUT/warp_stepper_gpu.json"
  # a cycle's collection of 4 runs, their own Warp pools in turn against one joint stepper
  timeout 120 "$PY" benchmarks/bench_batched.py collect --stepper warp --n-envs 24 --reps 3 \
    --out "$OUT/batched_gpu.json"
else
  echo "warp stepper: MuJoCo Warp not installed or sees no CUDA device; skipped"
fi
