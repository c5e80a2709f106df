"""Tasks, annotators and policies from other packages, without an edit of demoforge.

A package declares them under an entry-point group, as Gymnasium's ``entry_point`` does::

    [project.entry-points."demoforge.tasks"]
    my-task = "my_package.tasks:MY_TASK"          # a TaskSpec (or a TaskEnv class with one)

    [project.entry-points."demoforge.annotators"]
    my-annotator = "my_package.annotate:ENTRY"    # an AnnotatorEntry

    [project.entry-points."demoforge.policies"]
    my-policy = "my_package.policy:FAMILY"        # a PolicyFamily

Each group is loaded once, the first time a name is looked up that the built-in tables lack
(or a listing is asked for). A plugin that fails to import, or names an object of the wrong
kind, is one clear error naming the package and the entry point.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any, Literal

from demoforge.errors import DemoforgeError

Group = Literal["tasks", "annotators", "policies"]
_loaded: set[str] = set()


class PluginError(DemoforgeError):
    """A plugin that cannot be loaded, or that is not what its group expects."""


def load_object(target: str, what: str) -> Any:
    """The object ``package.module:Name`` names; a bad name is a :class:`PluginError`."""
    module_name, _, attribute = target.partition(":")
    if not module_name or not attribute:
        raise PluginError(f"{what} {target!r} is not of the form package.module:Name")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise PluginError(f"{what} {target!r}: cannot import {module_name}: {exc}") from None
    try:
        return getattr(module, attribute)
    except AttributeError:
        raise PluginError(f"{what} {target!r}: {module_name} has no {attribute!r}") from None


def load_plugins(group: Group) -> list[tuple[str, Any]]:
    """The objects of group ``demoforge.GROUP``'s entry points, as ``(where, object)``.

    Loaded the first time a group is asked for; later calls return nothing, so each registry
    registers a plugin once. ``where`` names the entry point, for the registry's errors.
    """
    if group in _loaded:
        return []
    _loaded.add(group)
    found = []
    for point in entry_points(group=f"demoforge.{group}"):
        where = f"entry point {point.name!r} ({point.value}) of group demoforge.{group}"
        try:
            found.append((where, point.load()))
        except Exception as exc:  # a broken plugin must not look like a missing task
            raise PluginError(f"{where} failed to load: {exc}") from None
    return found
