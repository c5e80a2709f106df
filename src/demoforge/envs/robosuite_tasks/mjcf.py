"""MJCF snippets made from primitives: the building blocks of the task models.

Every length is in metres, in the frame of the enclosing body. Colours are RGBA in [0, 1].
A geom with ``collide=False`` is visual only. robosuite counts only group-0 geoms for
inertia and renders only group 1, so a solid geom is a pair: a group-0 collision geom and a
group-1 visual twin (``<name>_vis``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

Vec = Sequence[float]

OBJECT_FRICTION = "1.5 0.02 0.001"  # sliding, torsional, rolling: grippable, does not spin
# The overview camera: 0.7 m beyond the table's far edge, looking back down at the robot.
OVERVIEW_CAMERA = '<camera name="overview" pos="0.75 0 1.5" xyaxes="0 1 0 -0.68 0 0.733"/>'


def _v(values: Vec) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


_VISUAL = ' contype="0" conaffinity="0" group="1" mass="0"'


def _geom(name: str, shape: str, collide: bool, extra: str) -> str:
    """``shape`` (type, pos, size, rgba attributes) as a visual geom, plus a collider if asked."""
    visual = f'<geom name="{name}_vis" {shape}{_VISUAL}/>'
    if not collide:
        return visual
    return f'<geom name="{name}" {shape} group="0" {extra}/>{visual}'


def box(
    name: str,
    pos: Vec,
    half: Vec,
    rgba: Vec,
    *,
    collide: bool = True,
    extra: str = "",
    rotation: Rotation | None = None,
) -> str:
    """A box geom centred at ``pos`` with half-extents ``half``, turned by ``rotation``."""
    shape = f'type="box" pos="{_v(pos)}" size="{_v(half)}" rgba="{_v(rgba)}"'
    if rotation is not None:
        shape += f' quat="{_v(rotation.as_quat(scalar_first=True))}"'
    return _geom(name, shape, collide, extra)


def ring(
    name: str,
    centre: Vec,
    radii: tuple[float, float],
    half_height: float,
    rgba: Vec,
    *,
    count: int,
    half: bool = False,
    rotation: Rotation | None = None,
    extra: str = "",
) -> list[str]:
    """A hollow cylinder of ``count`` boxes (``<name>_<i>``), axis z, turned by ``rotation``.

    ``radii`` (inner, outer) [m], as MimicGen's HollowCylinderObject lays them out: a box's
    inner face lies ``inner·cos(π/count)`` from the axis, its depth is ``(outer − inner)·
    cos(π/count)`` and its width ``2·outer·sin(π/count)``. ``half`` keeps the
    ``count // 2 + 1`` boxes at angles π down to 0, the +y half (a handle).
    """
    inner, outer = radii
    step = np.pi / count
    radial = (outer - inner) * np.cos(step) / 2  # half-depth of a box
    tangential = outer * np.sin(step)  # half-width of a box
    middle = inner * np.cos(step) + radial  # radius of the box centres
    turn = rotation or Rotation.identity()
    geoms = []
    for i in range(count // 2 + 1 if half else count):
        angle = np.pi - 2 * step * i
        local = middle * np.array([np.cos(angle), np.sin(angle), 0.0])
        geoms.append(
            box(
                f"{name}_{i}",
                np.asarray(centre) + turn.apply(local),
                (radial, tangential, half_height),
                rgba,
                extra=extra,
                rotation=turn * Rotation.from_euler("z", angle),
            )
        )
    return geoms


def cylinder(
    name: str,
    pos: Vec,
    radius: float,
    half_height: float,
    rgba: Vec,
    *,
    collide: bool = True,
    extra: str = "",
    rotation: Rotation | None = None,
) -> str:
    """A cylinder geom centred at ``pos``, its axis z turned by ``rotation``."""
    shape = (
        f'type="cylinder" pos="{_v(pos)}" size="{radius:.6g} {half_height:.6g}" rgba="{_v(rgba)}"'
    )
    if rotation is not None:
        shape += f' quat="{_v(rotation.as_quat(scalar_first=True))}"'
    return _geom(name, shape, collide, extra)


def body(name: str, pos: Vec, children: Sequence[str], *, joint: str = "") -> str:
    """A body at ``pos`` holding ``children`` (geoms, bodies) and an optional joint."""
    return f'<body name="{name}" pos="{_v(pos)}">{joint}{"".join(children)}</body>'


def object_attrs(density: float) -> str:
    """Geom attributes of a graspable object: ``density`` [kg/m³] and a grippy friction."""
    return f'density="{density:.6g}" friction="{OBJECT_FRICTION}" condim="4"'


def free_body(name: str, geoms: Sequence[str], *, damping: float = 0.0) -> str:
    """A free-floating object (its pose is set at reset); make its geoms with ``object_attrs``.

    ``damping`` [N·s/m, N·m·s/rad] of its free joint.
    """
    joint = f'<freejoint name="{name}_joint"/>'
    if damping:
        joint = f'<joint name="{name}_joint" type="free" damping="{damping:.6g}"/>'
    return f'<body name="{name}">{joint}{"".join(geoms)}</body>'


def inertial(pos: Vec, mass: float, diagonal: Vec, rotation: Rotation) -> str:
    """A body's own inertia: ``mass`` [kg] at ``pos``, ``diagonal`` [kg·m²] on axes ``rotation``."""
    quat = _v(rotation.as_quat(scalar_first=True))
    return (
        f'<inertial pos="{_v(pos)}" quat="{quat}" mass="{mass:.6g}" diaginertia="{_v(diagonal)}"/>'
    )


def hinge(
    name: str,
    axis: Vec,
    low: float,
    high: float,
    *,
    damping: float,
    frictionloss: float = 0.0,
    armature: float = 0.0,
) -> str:
    """A hinge joint about ``axis`` through the body origin, limited to [low, high] [rad].

    ``frictionloss`` [N·m] holds it where it was left (a switch that stays switched);
    ``armature`` [kg·m²] adds rotor inertia, which keeps a light part stable when a stiff
    gripper presses it against its limit.
    """
    return (
        f'<joint name="{name}" type="hinge" axis="{_v(axis)}" limited="true" '
        f'range="{low:.6g} {high:.6g}" damping="{damping:.6g}" '
        f'frictionloss="{frictionloss:.6g}" armature="{armature:.6g}"/>'
    )


def slide(
    name: str, axis: Vec, low: float, high: float, *, damping: float, frictionloss: float = 0.0
) -> str:
    """A slide joint along ``axis``, limited to [low, high] [m]; ``frictionloss`` [N] holds it."""
    return (
        f'<joint name="{name}" type="slide" axis="{_v(axis)}" limited="true" '
        f'range="{low:.6g} {high:.6g}" damping="{damping:.6g}" '
        f'frictionloss="{frictionloss:.6g}"/>'
    )
