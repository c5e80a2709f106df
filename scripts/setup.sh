#!/usr/bin/env bash
# Set up demoforge in a virtual environment (VENV, default .venv in the repository root).
#
#   scripts/setup.sh          the core: torch's CPU build, then demoforge with dev, ray and il
#                             (what the README's two set-up commands do)
#   scripts/setup.sh --all    everything: also the perception and robosuite extras, lerobot's
#                             and robomimic's dataset loaders, and the Debian packages they load
#                             (libusb for open3d; EGL and Mesa for MuJoCo's offscreen rendering),
#                             installed with apt-get as root or through sudo. CI runs this.
set -euo pipefail
cd "$(dirname "$0")/.."

usage() { sed -n '2,10s/^# \{0,1\}//p' "$0"; }
all=false
case "${1:-}" in
    "") ;;
    --all) all=true ;;
    -h | --help) usage; exit 0 ;;
    *) echo "setup.sh: unknown option '$1' (scripts/setup.sh --help)" >&2; exit 2 ;;
esac
venv="${VENV:-.venv}"

if $all; then
    debs="libusb-1.0-0 libegl1 libegl-mesa0 libgl1-mesa-dri libgl1"
    if ! command -v dpkg >/dev/null; then
        echo "setup.sh: not a Debian-like system; install the equivalents of: $debs" >&2
    elif ! dpkg -s $debs >/dev/null 2>&1; then
        if [ "$(id -u)" = 0 ]; then
            apt-get update -qq && apt-get install -y -qq $debs
        elif command -v sudo >/dev/null; then
            sudo apt-get update -qq && sudo apt-get install -y -qq $debs
        else
            echo "setup.sh: --all needs these Debian packages: apt-get install $debs" >&2
            exit 1
        fi
    fi
fi

python3 -m venv "$venv"
"$venv/bin/pip" install --quiet torch==2.13.0  # the CPU build, before anything can pull CUDA's
extras="dev,ray,il"
if $all; then extras="$extras,perception,robosuite"; fi
"$venv/bin/pip" install --quiet -e ".[$extras]"
if $all; then
    VENV="$venv" bash scripts/install-lerobot.sh
    VENV="$venv" bash scripts/install-robomimic.sh
fi
echo "demoforge $("$venv/bin/demoforge" --version | cut -d' ' -f2) set up in $venv ($extras$($all && echo ', lerobot, robomimic'))"
