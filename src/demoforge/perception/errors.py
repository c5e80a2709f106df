"""Errors of the perception stage."""

from __future__ import annotations

from demoforge.errors import DemoforgeError


class PerceptionError(DemoforgeError):
    """Perception input that cannot be used (bad camera parameters, an unreadable frame)."""


class RGBDFolderError(PerceptionError):
    """An RGB-D episode folder that is missing files or does not follow the documented format."""
