#!/usr/bin/env bash
# Install the robosuite tasks' extra (robosuite 1.5.1, MuJoCo 3.2-3.3) into the venv. Run after
# the README's set-up; VENV defaults to .venv in the repository root. robosuite 1.5.2 pins
# mink==0.0.5, which needs numpy<2; 1.5.1 takes a newer mink and keeps numpy 2.
set -euo pipefail
cd "$(dirname "$0")/.."
pip="${VENV:-.venv}/bin/pip"
python="${VENV:-.venv}/bin/python"

"$pip" install --quiet -e ".[robosuite]"
MUJOCO_GL=egl "$python" -c "import mujoco, robosuite; print('mujoco', mujoco.__version__, 'robosuite', robosuite.__version__)" 2>/dev/null
