"""The optional packages of the policy stage, imported only when they are needed.

``import demoforge.policy`` and ``demoforge --help`` load no torch: only the modules that
build, train or run the network import it, through :func:`require_torch`.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from demoforge.errors import require_module

_INSTALL_HINT = (
    "install the IL extra: pip install torch (its CPU build, first) and pip install -e '.[il]'"
)


def _require(module: str, what: str) -> ModuleType:
    return require_module(module, what, _INSTALL_HINT)


def require_torch() -> ModuleType:
    """The ``torch`` module, or a :class:`DependencyNotInstalled` naming the ``il`` extra."""
    return _require("torch", "the imitation-learning policy")


def require_pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (for loss-curve PNGs)."""
    matplotlib = _require("matplotlib", "plotting the loss curve")
    matplotlib.use("Agg", force=True)
    return importlib.import_module("matplotlib.pyplot")
