#!/usr/bin/env bash
# Install robomimic 0.3.0's dataset loader beside demoforge, without its pins: robomimic pins
# torch==2.0.1 and a torchvision that would replace the CPU torch with a CUDA build. Run after
# the README's set-up; VENV defaults to .venv in the repository root. Load a dataset after
# demoforge.make_torchvision_importable() (the README's Export section shows how).
set -euo pipefail
cd "$(dirname "$0")/.."
pip="${VENV:-.venv}/bin/pip"
python="${VENV:-.venv}/bin/python"

"$pip" install --quiet termcolor tqdm psutil
"$pip" install --quiet --no-deps "robomimic==0.3.0" "torchvision==0.28.0"
"$python" -c "
import torch
assert torch.__version__.endswith('+cpu'), torch.__version__
import demoforge
demoforge.make_torchvision_importable()
from robomimic.utils.dataset import SequenceDataset
"
