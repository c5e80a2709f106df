"""The hardware drivers' packages, imported only when a driver is built."""

from __future__ import annotations

from types import ModuleType

from demoforge.errors import require_module

INSTALL_HINT = "install the robot extra: pip install -e '.[robot]'"


def require(module: str, what: str) -> ModuleType:
    """Import ``module`` for ``what``, or raise :class:`DependencyNotInstalled`."""
    return require_module(module, what, INSTALL_HINT)
