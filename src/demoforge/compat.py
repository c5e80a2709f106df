"""Make PyPI's torchvision importable beside the CPU build of torch.

lerobot's and robomimic's dataset loaders import torchvision, and PyPI's Linux torchvision
wheels are CUDA builds: beside CPU torch their C++ ops cannot load, and ``import
torchvision`` fails with ``operator torchvision::nms does not exist``. Call
:func:`make_torchvision_importable` once before importing either loader.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

from demoforge.errors import DependencyNotInstalled

TORCHVISION_HINT = "scripts/install-lerobot.sh installs the torchvision that fits the CPU torch"

_torchvision_ops: Any = None  # keeps the op schemas defined below alive


def make_torchvision_importable() -> None:
    """Let torchvision's Python part import beside a torch whose build its C++ ops do not fit.

    When torchvision's ``_C`` extension cannot load, torchvision (0.2x) fails at import while
    registering a fake kernel for its ``nms``/``qnms`` ops, which were never defined. The
    dataset loaders use only torchvision's pure-Python parts (``transforms``), so this defines
    those two op schemas and imports again; the detection ops themselves stay unavailable.
    Where torchvision imports normally, nothing is changed. Safe to call more than once.

    Raises:
        DependencyNotInstalled: torchvision is not installed.
    """
    global _torchvision_ops
    if "torchvision" in sys.modules and sys.modules["torchvision"] is None:
        # hidden as broken from transformers (perception.deps): mend it here instead
        del sys.modules["torchvision"]
    try:
        importlib.import_module("torchvision")
        return
    except ImportError as exc:
        raise DependencyNotInstalled(f"torchvision is not installed; {TORCHVISION_HINT}") from exc
    except RuntimeError as exc:
        if "torchvision::" not in str(exc):
            raise
    import torch.library

    for name in [m for m in sys.modules if m == "torchvision" or m.startswith("torchvision.")]:
        del sys.modules[name]
    _torchvision_ops = torch.library.Library("torchvision", "DEF")
    _torchvision_ops.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
    _torchvision_ops.define("qnms(Tensor qdets, Tensor scores, float iou_threshold) -> Tensor")
    importlib.import_module("torchvision")
