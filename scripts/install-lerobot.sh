#!/usr/bin/env bash
# Install lerobot 0.4.4 beside demoforge without its torch/torchvision pins (which would
# replace the CPU torch with a CUDA build). Run after the README's set-up; VENV defaults to
# .venv in the repository root. The second group is what lerobot's policies (ACT's import
# pulls in every policy package, GR00T's diffusers included) need beyond its datasets; it is
# installed with huggingface-hub's pin so that diffusers does not lift it past transformers'.
set -euo pipefail
cd "$(dirname "$0")/.."
pip="${VENV:-.venv}/bin/pip"
python="${VENV:-.venv}/bin/python"

"$pip" install --quiet "datasets>=4,<5" "huggingface-hub>=0.34.2,<0.36" "av>=15,<16" \
    "accelerate>=1.10,<2" pandas pyarrow \
    "draccus==0.10.0" "imageio>=2.34,<3" "einops>=0.8,<0.9" "diffusers>=0.27.2,<0.36" \
    "pyserial>=3.5,<4" "deepdiff>=7.0.1,<9" "jsonlines>=4,<5" "termcolor>=2.4,<4"
"$pip" install --quiet --no-deps "lerobot==0.4.4" "torchvision==0.28.0"
"$python" -c "import torch; assert torch.__version__.endswith('+cpu'), torch.__version__"
