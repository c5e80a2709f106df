"""The hardware drivers' packages, imported only when a driver is built."""

from __future__ import annotations

import importlib
from types import ModuleType

from demoforge.errors import DependencyNotInstalled

INSTALL_HINT = "install the robot extra: pip install -e '.[robot]'"


def require(module: str, what: str) -> ModuleType:
    """Import ``module`` for ``what``, or raise :class:`DependencyNotInstalled`."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise DependencyNotInstalled(
            f"{what} needs {module}, which is not installed; {INSTALL_HINT}"
        ) from exc
