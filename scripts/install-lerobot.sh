#!/usr/bin/env bash
# Install lerobot 0.4.4 beside demoforge without its torch/torchvision pins (which would
# replace the CPU torch with a CUDA build). Run after the README's set-up; VENV defaults to
# .venv in the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
pip="${VENV:-.venv}/bin/pip"
python="${VENV:-.venv}/bin/python"

"$pip" install --quiet "datasets>=4,<5" "huggingface-hub>=0.34.2,<0.36" "av>=15,<16" \
    "accelerate>=1.10,<2" pandas pyarrow
"$pip" install --quiet --no-deps "lerobot==0.4.4" "torchvision==0.28.0"
"$python" -c "import torch; assert torch.__version__.endswith('+cpu'), torch.__version__"
