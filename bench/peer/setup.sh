#!/usr/bin/env bash
# Creates bench/peer/.venv with the PyTorch peer's requirements:
#   bench/peer/setup.sh            (then: skillgraph bench graph --peer torch, bench marl --peer torch)
# PYTHON picks the interpreter (default python3). Needs about 8 GB of free disk: PyPI's Linux
# torch wheel brings the NVIDIA CUDA packages with it.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
python="${PYTHON:-python3}"
venv="$here/.venv"

free_kib="$(df -Pk "$here" | awk 'NR == 2 { print $4 }')"
if [ "$free_kib" -lt $((8 * 1024 * 1024)) ]; then
    echo "setup.sh: $(( free_kib / 1024 / 1024 )) GiB free under $here; torch and its CUDA packages need about 8 GiB" >&2
    exit 1
fi
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --no-cache-dir -r "$here/requirements.txt"
"$venv/bin/python" -c 'import torch; print("torch", torch.__version__, "in", torch.__file__)'
