"""Annotation F (paper §III-B): demo → key poses, objects and adaptation rules; storage.

The names below load on first use, so that the annotator registry
(:mod:`demoforge.annotate.registry`), which the CLI reads at start-up, imports nothing heavy.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Annotator": "base",
    "SourceRef": "base",
    "HeuristicAnnotator": "heuristic",
    "HeuristicConfig": "heuristic",
    "heuristic_variants": "heuristic",
    "load_annotation": "store",
    "load_annotations": "store",
    "save_annotation": "store",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
