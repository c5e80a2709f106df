"""The optional packages of perception, imported only when a function needs them.

``import demoforge.perception`` loads no open3d, transformers or torch; the functions that
need one call :func:`require`, which names the ``perception`` extra when it is missing.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from demoforge.errors import DependencyNotInstalled

INSTALL_HINT = "install the perception extra: pip install -e '.[perception]'"


def require(module: str, what: str) -> ModuleType:
    """Import ``module`` for ``what``, or raise :class:`DependencyNotInstalled`."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise DependencyNotInstalled(
            f"{what} needs {module}, which is not installed; {INSTALL_HINT}"
        ) from exc


def have_open3d() -> bool:
    """Whether open3d can be imported (registration falls back to numpy/scipy without it)."""
    try:
        importlib.import_module("open3d")
    except ImportError:
        return False
    return True
