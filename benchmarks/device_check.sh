#!/usr/bin/env bash
# The GPU checks in one go (under 5 minutes on one GPU): the CUDA tests, then the device
# benchmark, whose JSON lands in $OUT (or benchmarks/results/). Run from the repository root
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
