#!/usr/bin/env bash
# GPU run of the core figure and of the scaling curves, for a person with an NVIDIA GPU.
# Not run in this repository's CI (no GPU there); no GPU numbers are claimed in docs/benchmarks.md.
#
#   pip install -e '.[cuda]'   # jax[cuda12]
#   bash benchmarks/gpu.sh     # writes benchmarks/results/gpu/*.json
set -euo pipefail
cd "$(dirname "$0")/.."
out=benchmarks/results/gpu
mkdir -p "$out"
export JAX_PLATFORMS=cuda
export XLA_PYTHON_CLIENT_PREALLOCATE=false   # so that the peak-memory figures mean something
python -c "import jax; d = jax.devices(); print(d); assert d[0].platform == 'gpu', 'no GPU'"
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm --format=csv | tee "$out/nvidia-smi.csv"
python -m benchmarks.jax_bench core --devices 1 --out "$out/core.json"
python -m benchmarks.jax_bench scaling --devices 1 --out "$out/scaling_float32.json"
python -m benchmarks.jax_bench scaling --devices 1 --x64 --out "$out/scaling_float64.json"
python -m benchmarks.jax_bench growth --devices 1 --out "$out/growth.json"
echo "results in $out"
