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


def load_plugins(group: Group) -> None:
    """Register every entry point of ``demoforge.GROUP`` (once per process)."""
    if group in _loaded:
        return
    _loaded.add(group)
    for point in entry_points(group=f"demoforge.{group}"):
        where = f"entry point {point.name!r} ({point.value}) of group demoforge.{group}"
        try:
            found = point.load()
        except Exception as exc:  # a broken plugin must not look like a missing task
            raise PluginError(f"{where} failed to load: {exc}") from None
        _register(group, found, where)


def _register(group: Group, found: Any, where: str) -> None:
    if group == "tasks":
        from demoforge.envs.base import TaskSpec
        from demoforge.envs.registry import register_task

        spec = found if isinstance(found, TaskSpec) else getattr(found, "spec", None)
        if not isinstance(spec, TaskSpec):
            raise PluginError(f"{where} is not a TaskSpec or a TaskEnv class with a `spec`")
        register_task(spec)
    elif group == "annotators":
        from demoforge.annotate.registry import AnnotatorEntry, register_annotator

        if not isinstance(found, AnnotatorEntry):
            raise PluginError(f"{where} is not an AnnotatorEntry")
        register_annotator(found)
    else:
        from demoforge.policy.families import PolicyFamily, register_family

        if not isinstance(found, PolicyFamily):
            raise PluginError(f"{where} is not a PolicyFamily")
        register_family(found)
