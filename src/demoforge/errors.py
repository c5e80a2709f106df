"""The error hierarchy. Library code raises these; only ``cli.py`` maps them to exit codes."""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Iterable
from types import ModuleType


class DemoforgeError(Exception):
    """Root of every error demoforge raises on purpose; its message says what to do."""


class Interrupted(DemoforgeError):
    """The user stopped a command (Ctrl-C or SIGTERM); the message says what was kept."""

    exit_code = 130


class InvalidSettings(DemoforgeError):
    """Settings a config refused; :func:`invalid_settings` words the message."""


def invalid_settings(exc: ValueError) -> InvalidSettings:
    """One line for what a config refused: each field of a pydantic error, else the message."""
    errors = getattr(exc, "errors", None)
    if callable(errors):  # pydantic's ValidationError, without importing pydantic here
        problems = "; ".join(
            f"{'.'.join(map(str, e['loc'])) or 'config'}: {e['msg']}" for e in errors()
        )
    else:
        problems = str(exc)
    return InvalidSettings(f"invalid settings: {problems}")


class UnknownTaskError(DemoforgeError, KeyError):
    """A task name that is not in the registry."""

    def __init__(self, name: str, known: Iterable[str]) -> None:
        known = sorted(known)
        close = difflib.get_close_matches(name, known, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        super().__init__(f"unknown task {name!r}; known tasks: {', '.join(known)}.{hint}")
        self.name = name

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class UnknownArmError(DemoforgeError, ValueError):
    """A robot arm the task does not run on (a ValueError, so a config field can raise it)."""


class DatasetError(DemoforgeError):
    """A dataset file that is missing, corrupt, or not in the expected layout."""


class ExportError(DatasetError):
    """An export that cannot be made (empty source, existing output, unusable options)."""


class TrajectoryImportError(DemoforgeError):
    """An external trajectory or scene file that cannot be turned into a demo."""


class SceneError(DemoforgeError):
    """A scene description that does not fit the task (missing objects, bad poses)."""


class DependencyNotInstalled(DemoforgeError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""


def require_module(module: str, what: str, install_hint: str) -> ModuleType:
    """Import ``module`` for ``what``, or raise :class:`DependencyNotInstalled` with the hint."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise DependencyNotInstalled(
            f"{what} needs {module}, which is not installed; {install_hint}"
        ) from exc
