"""The optional packages of perception, imported only when a function needs them.

``import demoforge.perception`` loads no open3d, transformers or torch; the functions that
need one call :func:`require`, which names the ``perception`` extra when it is missing.
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType
from typing import Any

from demoforge.errors import require_module
from demoforge.perception.errors import PerceptionError

INSTALL_HINT = "install the perception extra: pip install -e '.[perception]'"


def require(module: str, what: str) -> ModuleType:
    """Import ``module`` for ``what``, or raise :class:`DependencyNotInstalled`."""
    return require_module(module, what, INSTALL_HINT)


def have_open3d() -> bool:
    """Whether open3d can be imported (registration falls back to numpy/scipy without it)."""
    try:
        importlib.import_module("open3d")
    except ImportError:
        return False
    return True


def require_transformers(what: str) -> ModuleType:
    """Import transformers for ``what`` (with torch), or raise :class:`DependencyNotInstalled`.

    A torchvision that is installed but cannot be imported (built for another torch) makes
    transformers fail to import any model; transformers needs torchvision only for its fast
    image processors, so such a torchvision is hidden from it and the slow (PIL) processors
    are used.
    """
    require("torch", what)
    broken = _hide_broken_torchvision()
    transformers = require("transformers", what)
    if broken:  # transformers may have looked for torchvision before it was hidden
        import_utils = importlib.import_module("transformers.utils.import_utils")
        import_utils._torchvision_available = False  # type: ignore[attr-defined]
    return transformers


def _hide_broken_torchvision() -> bool:
    """Whether torchvision is installed but fails to import (then it is hidden from imports)."""
    if "torchvision" in sys.modules:
        return sys.modules["torchvision"] is None
    try:
        importlib.import_module("torchvision")
    except ImportError:
        return False  # not installed: transformers sees that itself
    except Exception:  # installed but broken, e.g. "operator torchvision::nms does not exist"
        for name in [n for n in sys.modules if n == "torchvision" or n.startswith("torchvision.")]:
            del sys.modules[name]
        sys.modules["torchvision"] = None  # type: ignore[assignment]  # find_spec: not found
        return True
    return False


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type name when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def load_pretrained(
    model_class: str, processor_class: str, name_or_path: str, label: str, needs: str
) -> tuple[Any, Any]:
    """A transformers model and its processor from a Hub name or a local folder.

    ``label`` names the model in errors (e.g. "SAM"); ``needs`` says what a local folder
    must hold. Any failure to load is one :class:`PerceptionError`.
    """
    transformers = require_transformers(label)
    try:
        processor = getattr(transformers, processor_class).from_pretrained(name_or_path)
        model = getattr(transformers, model_class).from_pretrained(name_or_path)
    except (OSError, ValueError) as exc:
        raise PerceptionError(
            f"cannot load {label} from {name_or_path!r}: {first_line(exc)}; give a Hugging "
            f"Face model name (fetched once, needs the network) or a local folder holding {needs}"
        ) from exc
    return model, processor
