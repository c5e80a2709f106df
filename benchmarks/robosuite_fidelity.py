"""Our robosuite tasks beside MimicGen's own definitions: every dimension, range and check.

    .venv/bin/python benchmarks/robosuite_fidelity.py   # -> results/robosuite-fidelity.md

MimicGen's values are facts read by hand from NVlabs/mimicgen (each row names its file; the
commit is in the table's header) and written here; ours are read from the compiled MuJoCo
model of the task (sizes, joints, masses) or from the task's constants (ranges, checks), so
the table follows the code. A row matches when the numbers agree to 0.01 % (the model's XML
keeps 6 digits); one that does not says why. Needs the ``robosuite`` extra. Coffee and
mug-cleanup, for now.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import cast

import numpy as np
from provenance import commit_and_date, write_table

from demoforge.envs import make_env, task_spec
from demoforge.envs.experts.poses import yaw_of
from demoforge.envs.robosuite_tasks import coffee, mug_cleanup, world

# NVlabs/mimicgen at the commits read (main, 2024); the lid and drip-plate XMLs only survive
# under the package's earlier name, mimicgen_envs/.
MIMICGEN = (
    "NVlabs/mimicgen (coffee.py bcc9261, composite_body/*.py ea09885, mimicgen_envs 0386e2e; "
    "mug_cleanup.py 9d2a459, shapenet_core/mugs bcc9261 and ea09885); drawer.xml from the forks "
    "helenlu66/mimicgen 26c1ea1 (its slide range) and mingxi-jia/mimicgen 1069e7f, alike but "
    "for the range (−1, 1) and the handle's names (NVlabs' own copy was not in the index read)"
)
ENV = "envs/robosuite/coffee.py"
MACHINE = "models/robosuite/objects/composite_body/coffee_machine.py"
CUP = "models/robosuite/objects/composite_body/cup.py, composite/hollow_cylinder.py"
ASSETS = "models/robosuite/assets/objects/"
CONFIGS = "scripts/generate_core_configs.py"


@dataclass(frozen=True)
class Row:
    """One fact: MimicGen's ``theirs`` (from ``source``) beside ``ours(env)``."""

    quantity: str
    theirs: Sequence[float]
    source: str
    ours: Callable[[world.SuiteTask], Sequence[float]]
    why: str = ""  # why ours differs, when it does


def _geom(env: world.SuiteTask, name: str) -> np.ndarray:
    model = env.sim.model
    return np.asarray(model.geom_size[model.geom_name2id(name)])


def _in_machine(env: world.SuiteTask, body: str) -> np.ndarray:
    """``body``'s origin in the machine frame (the reset machine is at its d0 pose)."""
    machine = env.body_pose("coffee_machine")
    return np.asarray(machine.inv().transform_points(env.body_pose(body).position))


def _joint(env: world.SuiteTask, name: str) -> tuple[np.ndarray, float]:
    model = env.sim.model
    joint = model.joint_name2id(name)
    return np.asarray(model.jnt_range[joint]), float(model.dof_damping[model.jnt_dofadr[joint]])


def _holder_walls(env: world.SuiteTask) -> int:
    """How many collision boxes make the holder's ring (``holder_wall_<i>``)."""
    model = env.sim.model
    names = (model.geom(g).name for g in range(model.ngeom))
    return sum(bool(re.fullmatch(r"holder_wall_\d+", name)) for name in names)


def _pod_yaws(env: world.SuiteTask) -> list[float]:
    """The largest yaw [rad], either sign, of the pod over 50 scenes drawn in d0 and in d1."""
    d1 = cast(world.SuiteTask, make_env("coffee-d1", render_on_reset=False))
    try:
        rng = np.random.default_rng(0)

        def largest(task: world.SuiteTask) -> float:
            scenes = (task.sample_scene(rng, None) for _ in range(50))
            return max(abs(yaw_of(scene.object_poses["coffee_pod"])) for scene in scenes)

        return [largest(env), largest(d1)]
    finally:
        d1.close()


def _wall_faces(env: world.SuiteTask) -> list[float]:
    """Inner face radius, box half-depth and half-width of the holder's ring."""
    model = env.sim.model
    wall = model.geom_name2id("holder_wall_0")
    size, pos = model.geom_size[wall], model.geom_pos[wall]
    return [float(np.linalg.norm(pos[:2]) - size[0]), float(size[0]), float(size[1])]


def _contact(env: world.SuiteTask, name: str) -> list[float]:
    model = env.sim.model
    geom = model.geom_name2id(name)
    return [*model.geom_solref[geom], *model.geom_solimp[geom][:3]]


def _cos(n: int) -> float:
    return float(np.cos(np.pi / n))


def _shared(env_file: str) -> list[Row]:
    """The set-up every task shares (world.py), as ``env_file`` sets it."""
    return [
        Row(
            "table: size [m], top [m] (shared)",
            [0.8, 0.8, 0.05, 0.8],
            f"{env_file} (__init__)",
            lambda e: [*world.TABLE_SIZE, world.TABLE_TOP],
        ),
        Row(
            "control frequency [Hz] (shared)",
            [20],
            f"{env_file} (__init__)",
            lambda e: [e._env.control_freq],
        ),
        Row(
            "robot start noise: gaussian, magnitude (shared)",
            [0.02],
            f'{env_file} ("default")',
            lambda e: [world.START_NOISE],
            "drawn from the scene's seed, not robosuite's global RNG: a replay is exact",
        ),
    ]


LID_TOP = 2 * 0.1105 - 0.0095 + 0.005  # MimicGen's lid centre over the machine's bottom [m]
COFFEE: list[Row] = [
    Row(
        "pod: radius [m]",
        [0.0243],
        f"{ASSETS}coffee_pod.xml (horizontal_radius_site)",
        lambda e: [_geom(e, "pod_geom")[0]],
        "a cylinder of the mesh's bounding size: the mesh (binary STL) was not readable",
    ),
    Row(
        "pod: half-height [m]",
        [0.023103],
        f"{ASSETS}coffee_pod.xml (bottom/top sites)",
        lambda e: [_geom(e, "pod_geom")[1]],
    ),
    Row(
        "pod: friction (slide, spin, roll)",
        [1.0, 1.0, 1.0],
        f"{ASSETS}coffee_pod.xml",
        lambda e: list(e.sim.model.geom_friction[e.sim.model.geom_name2id("pod_geom")]),
    ),
    Row(
        "pod: density [kg/m³]",
        [100.0],
        f"{ASSETS}coffee_pod.xml",
        lambda e: [
            e.sim.model.body_mass[e.sim.model.body_name2id("coffee_pod")]
            / (np.pi * coffee.POD_RADIUS**2 * 2 * coffee.POD_HALF_HEIGHT)
        ],
    ),
    Row(
        "pod: contact solref, solimp",
        [0.001, 1, 0.998, 0.998, 0.001],
        f"{ASSETS}coffee_pod.xml",
        lambda e: _contact(e, "pod_geom"),
    ),
    Row(
        "holder walls: contact solref, solimp",
        [0.02, 1, 0.9, 0.95, 0.001],
        CUP,
        lambda e: _contact(e, "holder_wall_0"),
    ),
    Row(
        "holder: outer, inner radius [m]",
        [0.0295, 0.025],
        f"{MACHINE} (CupObject args)",
        lambda e: list(coffee.HOLDER_RADII[::-1]),
    ),
    Row(
        "holder: half-height, floor half-thickness, floor lift [m]",
        [0.028, 0.005, 0.002],
        f"{MACHINE} (cup_height is a half-height: {CUP})",
        lambda e: [coffee.HOLDER_HALF_HEIGHT, *coffee.HOLDER_FLOOR],
    ),
    Row("holder: boxes in the ring", [64], MACHINE, lambda e: [_holder_walls(e)]),
    Row(
        "holder: box inner face, half-depth, half-width [m]",
        [0.025 * _cos(64), 0.0045 * _cos(64) / 2, 0.0295 * np.sin(np.pi / 64)],
        CUP,
        _wall_faces,
    ),
    Row(
        "holder: clearance around the pod [mm]",
        [(0.025 * _cos(64) - 0.0243) * 1000],
        CUP,
        lambda e: [(_wall_faces(e)[0] - _geom(e, "pod_geom")[0]) * 1000],
    ),
    Row(
        "lid: half-size [m]",
        [0.0295, 0.044, 0.0095],
        "mimicgen_envs/models/robosuite/assets/objects/coffee_lid.xml (sites)",
        lambda e: list(_geom(e, "lid_plate")),
        "a box of the mesh's bounding size",
    ),
    Row(
        "lid: density [kg/m³]",
        [1000.0],
        "mimicgen_envs/models/robosuite/assets/objects/coffee_lid.xml",
        lambda e: [
            e.sim.model.body_mass[e.sim.model.body_name2id("lid")]
            / np.prod(2 * _geom(e, "lid_plate"))
        ],
    ),
    Row(
        "lid hinge: range [rad], damping",
        [0.0, 2 * np.pi / 3, 0.005],
        MACHINE,
        lambda e: [*_joint(e, "lid_hinge")[0], _joint(e, "lid_hinge")[1]],
    ),
    Row(
        "lid: start angle [rad]",
        [2 * np.pi / 3],
        f"{ENV} (_reset_internal)",
        lambda e: [e.joint_position("lid_hinge")],
    ),
    Row(
        "tower: half-size [m]",
        [0.0865, 0.1005, 0.1105],
        f"{ASSETS}coffee_body.xml (sites)",
        lambda e: list(_geom(e, "tower")),
        "a box whose top is cut to the shut lid's underside (20.7 cm, not 22.1): a full box "
        "would stop the lid short of 2π/3; the mesh's own shape was not readable",
    ),
    Row(
        "drip plate: half-size [m]",
        [0.042, 0.05, 0.005],
        "mimicgen_envs/models/robosuite/assets/objects/coffee_base.xml (sites)",
        lambda e: list(_geom(e, "drip_plate")),
    ),
    Row(
        "holder's bracket: half-size [m]",
        [0.01, 0.9 * (0.044 - 0.0295), 0.005],
        f"{MACHINE} (pod_holder_holder)",
        lambda e: list(_geom(e, "bridge")),
    ),
    Row(
        "holder centre in the machine frame (y, z over the table) [m]",
        [0.1005 - 0.05 + 2 * 0.9 * 0.0145 + 0.0295, 2 * 0.1105 - 2 * 0.0095 - 0.028],
        f"{MACHINE} (locations_relative_to_corner)",
        lambda e: list(_in_machine(e, "pod_holder")[1:]),
    ),
    Row(
        "hinge in the machine frame (y, z over the table) [m]",
        [0.1005 - 0.05 + 0.01, LID_TOP],
        MACHINE,
        lambda e: list(_in_machine(e, "lid")[1:]),
    ),
    Row(
        "fixed cup: outer, inner radius, half-height [m]",
        [0.03, 0.025, 0.025],
        MACHINE,
        lambda e: [*coffee.MUG_RADII[::-1], coffee.MUG_HALF_HEIGHT],
    ),
    Row(
        "fixed cup's handle: outer, inner radius, half-thickness [m]",
        [0.015, 0.01, 0.003],
        MACHINE,
        lambda e: [*coffee.MUG_HANDLE_RADII[::-1], coffee.MUG_HANDLE_HALF_THICKNESS],
    ),
    Row(
        "machine: joints to the world",
        [6],
        f'{MACHINE} (joints="default": a free joint)',
        lambda e: [e.sim.model.body_dofnum[e.sim.model.body_name2id("coffee_machine")]],
        "welded to the table, as our other fixtures: MimicGen's is a free body of density 1000 "
        "(of a mesh whose mass we could not read)",
    ),
    Row(
        "success: pod axis off the holder's, at most [m]",
        [0.0295 - 0.0243],
        f"{ENV} (_check_pod: r_diff)",
        lambda e: [coffee.HOLDER_RADII[1] - coffee.POD_RADIUS],
    ),
    Row(
        "success: pod bottom over holder centre − this [m]",
        [0.028],
        f"{ENV} (_check_pod)",
        lambda e: [coffee.HOLDER_HALF_HEIGHT],
    ),
    Row(
        "success: pod top under lid centre − this [m]",
        [0.0095],
        f"{ENV} (_check_pod)",
        lambda e: [coffee.LID_HALF[2]],
    ),
    Row(
        "success: lid shut below [deg]",
        [15.0],
        f"{ENV} (_check_lid; its comment says 5)",
        lambda e: [np.degrees(coffee.LID_CLOSED)],
    ),
    Row(
        "D0 machine: x, y [m], yaw [rad]",
        [0.0, -0.1, -np.pi / 6],
        f"{ENV} (Coffee_D0)",
        lambda e: list(coffee.D0_MACHINE),
    ),
    Row(
        "D0 pod: x range, y range [m]",
        [-0.13, -0.07, 0.17, 0.23],
        f"{ENV} (Coffee_D0)",
        lambda e: [*coffee.D0_POD[0], *coffee.D0_POD[1]],
    ),
    Row(
        "D1 machine: x, y range [m], yaw range [rad]",
        [0.05, 0.15, -0.2, -0.1, -np.pi / 6, np.pi / 3],
        f"{ENV} (Coffee_D1)",
        lambda e: [v for pair in coffee.D1_MACHINE for v in pair],
    ),
    Row(
        "D1 pod: x range, y range [m]",
        [-0.2, 0.05, 0.17, 0.3],
        f"{ENV} (Coffee_D1)",
        lambda e: [*coffee.D1_POD[0], *coffee.D1_POD[1]],
    ),
    Row("pod: largest yaw, either sign, in D0, D1 [rad]", [0.0, 0.0], f"{ENV} (z_rot)", _pod_yaws),
    Row(
        "subtask 1 (pod, ends at grasp): end offset [steps]",
        [5, 10],
        CONFIGS,
        lambda e: list(_offset("coffee", 0)),
    ),
    *_shared(ENV),
]


def _offset(task: str, subtask: int) -> tuple[int, int]:
    spec = task_spec(task).hand_spec
    assert spec is not None
    return spec.subtask_ends[subtask].offset_range


MUG_ENV = "envs/robosuite/mug_cleanup.py"
DRAWER_XML = "models/robosuite/assets/objects/drawer.xml"
MUGS = "models/robosuite/assets/shapenet_core/mugs/"
# the mesh's collision pieces (12 in the index) in ShapeNet's normalised units, times the mesh
# scale of model.xml (0.15 in 345d3e72's and 8012f52d's; 3143a4ac's model.xml is not in the
# index) and the task's 0.8
MUG_PIECES = f"{MUGS}3143a4ac/collision/*.obj x 0.15 x 0.8"
MUG_SCALE = 0.15 * 0.8


def _box(env: world.SuiteTask, *, name: str) -> list[float]:
    """A box geom's centre (its body's frame) and half-size [m]."""
    model = env.sim.model
    geom = model.geom_name2id(name)
    return [*model.geom_pos[geom], *model.geom_size[geom]]


def _body(env: world.SuiteTask, name: str) -> int:
    return int(env.sim.model.body_name2id(name))


def _mug_geoms(env: world.SuiteTask) -> list[int]:
    model = env.sim.model
    mug = _body(env, "mug")
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] == mug and model.geom_contype[g]]


def _mug_ring(env: world.SuiteTask) -> list[float]:
    """The mug wall's axis (y), inner and outer radius, bottom and top (z), mug frame [m]."""
    model = env.sim.model
    walls = [g for g in _mug_geoms(env) if model.geom(g).name.startswith("mug_wall_")]
    axis = np.mean(model.geom_pos[walls], axis=0)
    wall = walls[0]
    (depth, _, half), pos = model.geom_size[wall], model.geom_pos[wall]
    cos = np.cos(np.pi / len(walls))
    inner = (np.linalg.norm(pos[:2] - axis[:2]) - depth) / cos
    return [axis[1], inner, inner + 2 * depth / cos, pos[2] - half, pos[2] + half]


def _mug_density(env: world.SuiteTask) -> float:
    model = env.sim.model
    volume = 0.0
    for g in _mug_geoms(env):
        size = model.geom_size[g]
        box = model.geom_type[g] == 6  # mjGEOM_BOX; the floor is a cylinder
        volume += 8 * np.prod(size) if box else 2 * np.pi * size[0] ** 2 * size[1]
    return float(model.body_mass[_body(env, "mug")] / volume)


def _handle(env: world.SuiteTask) -> list[float]:
    """The handle's outer bar from/to (y), its loop's bottom/top (z), its half-width [m]."""
    centre, half = np.split(np.array(_box(env, name="mug_handle_outer")), 2)
    return [
        centre[1] - half[1],
        centre[1] + half[1],
        centre[2] - half[2],
        centre[2] + half[2],
        half[0],
    ]


def _drawer_inertia(env: world.SuiteTask) -> list[float]:
    model = env.sim.model
    drawer = _body(env, "drawer")
    return [model.body_mass[drawer], *model.body_inertia[drawer]]


def _cabinet_rows() -> list[Row]:
    return [
        Row(
            f"{name}: centre, half-size [m]",
            [*centre, *half],
            DRAWER_XML,
            partial(_box, name=name),
        )
        for name, (centre, half) in {
            "cabinet_left": ((-0.11, 0, 0.065), (0.008, 0.112, 0.064)),
            "cabinet_right": ((0.11, 0, 0.065), (0.008, 0.112, 0.064)),
            "cabinet_back": ((0, 0.092, 0.062), (0.102, 0.008, 0.064)),
            "cabinet_bottom": ((0, -0.008, 0.004), (0.102, 0.102, 0.014)),
            "cabinet_top": ((0, 0.01, 0.121), (0.102, 0.102, 0.008)),
            "cabinet_post_left": ((-0.102, -0.1, 0.065), (0.012, 0.012, 0.064)),
            "cabinet_post_right": ((0.102, -0.1, 0.065), (0.012, 0.012, 0.064)),
            "drawer_front": ((0, -0.095, 0.007), (0.088, 0.010, 0.046)),
            "drawer_back": ((0, 0.065, 0.008), (0.095, 0.008, 0.028)),
            "drawer_left": ((-0.072, 0, 0), (0.008, 0.084, 0.028)),
            "drawer_right": ((0.072, 0, 0), (0.008, 0.084, 0.028)),
            "drawer_bottom": ((0, 0, -0.04), (0.08, 0.09, 0.008)),
        }.items()
    ]


CAPSULE = "a cylinder of the capsule's radius, as long as the capsule with its caps"
MUG_CLEANUP: list[Row] = [
    Row(
        "cabinet: origin over the table [m]",
        [0.005],
        f"{MUG_ENV} (_reset_internal: z = 0.805)",
        lambda e: [e.body_pose("cabinet").position[2] - world.TABLE_TOP],
    ),
    *_cabinet_rows(),
    Row(
        "drawer frame in the cabinet frame [m]",
        [0, -0.01, 0.076],
        DRAWER_XML,
        lambda e: list(e.sim.model.body_pos[_body(e, "drawer")]),
    ),
    Row(
        "drawer handle bar: centre [m], radius, half-length [m]",
        [0, -0.16, 0.04, 0.009, 0.05],
        f"{DRAWER_XML} (capsule along x)",
        lambda e: _box(e, name="drawer_handle_bar")[:5],
        CAPSULE,
    ),
    Row(
        "drawer handle posts: x, y centre [m], radius, half-length [m]",
        [0.05, -0.13, 0.009, 0.03],
        f"{DRAWER_XML} (capsules along y)",
        lambda e: [
            *_box(e, name="drawer_handle_post_1")[:2],
            *_box(e, name="drawer_handle_post_1")[3:5],
        ],
        CAPSULE,
    ),
    Row(
        "drawer: mass [kg], principal inertia [kg·m²]",
        [7.85398, 0.923301, 0.764585, 0.168533],
        f"{DRAWER_XML} (inertial)",
        _drawer_inertia,
    ),
    Row(
        "drawer slide: range [m], damping [N·s/m]",
        [-1.0, 0.0, 100.0],
        f"{DRAWER_XML} (helenlu66's drawer.xml and drawer_long.xml; mingxi-jia's: -1, 1)",
        lambda e: [*_joint(e, "drawer_slide")[0], _joint(e, "drawer_slide")[1]],
    ),
    Row(
        "drawer: fully open at [m]",
        [-0.135],
        f"{MUG_ENV} (_reset_internal comment; drawer.xml: back wall on the front posts)",
        lambda e: [-mug_cleanup.DRAWER_TRAVEL],
    ),
    Row(
        "mug: ShapeNet id 3143a4ac, scale (model.xml's 0.15 x the task's 0.8)",
        [MUG_SCALE],
        f"{MUG_ENV} (shapenet_scale); {MUGS}345d3e72/model.xml, 8012f52d/model.xml",
        lambda e: [mug_cleanup.MUG_SCALE],
    ),
    Row(
        "mug: axis (y), inner, outer radius, bottom, top (z) in its frame [m]",
        [x * MUG_SCALE for x in (-0.147, 0.2065, 0.2395, -0.2576, 0.2789)],
        MUG_PIECES,
        _mug_ring,
    ),
    Row(
        "mug: floor thickness [m]",
        [0.0787 * MUG_SCALE],
        MUG_PIECES,
        lambda e: [2 * e.sim.model.geom_size[e.sim.model.geom_name2id("mug_floor")][1]],
    ),
    Row(
        "mug handle: outer bar from, to (y), loop bottom, top (z), half-width (x) [m]",
        [x * MUG_SCALE for x in (0.2436, 0.2939, -0.087, 0.181, 0.04)],
        f"{MUG_PIECES} (pieces 7, 9, 24)",
        _handle,
    ),
    Row("mug: density [kg/m³]", [100.0], f"{MUG_ENV} (BlenderObject)", lambda e: [_mug_density(e)]),
    Row(
        "mug: contact solref, solimp; friction",
        [0.001, 1, 0.998, 0.998, 0.001, 1, 1, 1],
        f"{MUG_ENV} (BlenderObject)",
        lambda e: [
            *_contact(e, "mug_wall_0"),
            *e.sim.model.geom_friction[e.sim.model.geom_name2id("mug_wall_0")],
        ],
    ),
    Row(
        "mug: contact margin [m]",
        [0.001],
        f"{MUG_ENV} (BlenderObject)",
        lambda e: [e.sim.model.geom_margin[e.sim.model.geom_name2id("mug_wall_0")]],
        "left out: with it our mug rests at the margin's edge and its contact with the drawer's "
        "bottom, the success check, holds in 62 % of steps (measured resting in the closed "
        "drawer, 40 steps); without it, in all",
    ),
    Row(
        "mug: free joint damping",
        [0.0005],
        f"{MUG_ENV} (BlenderObject)",
        lambda e: [e.sim.model.dof_damping[e.sim.model.body_dofadr[_body(e, "mug")]]],
    ),
    Row(
        "success: drawer closed, joint above [m]",
        [-0.01],
        f"{MUG_ENV} (_check_success)",
        lambda e: [mug_cleanup.DRAWER_CLOSED],
    ),
    Row(
        "success: upright, 1 − z·z below",
        [1e-3],
        f"{MUG_ENV} (_check_success); in the drawer: touching its drawer_bottom geom",
        lambda e: [mug_cleanup.MUG_UPRIGHT],
    ),
    Row(
        "D0 cabinet: x, y [m], yaw [rad]",
        [0.0, 0.3, 0.0],
        f"{MUG_ENV} (MugCleanup)",
        lambda e: list(mug_cleanup.D0_CABINET),
    ),
    Row(
        "D0 mug: x, y range [m]",
        [-0.15, 0.15, -0.25, -0.1],
        f"{MUG_ENV} (MugCleanup)",
        lambda e: [*mug_cleanup.D0_MUG[0], *mug_cleanup.D0_MUG[1]],
    ),
    Row(
        "D1 cabinet: x, y range [m], yaw range [rad]",
        [-0.15, 0.05, 0.25, 0.35, -np.pi / 6, np.pi / 6],
        f"{MUG_ENV} (MugCleanup_D1)",
        lambda e: [v for pair in mug_cleanup.D1_CABINET for v in pair],
    ),
    Row(
        "D1 mug: x, y range [m]",
        [-0.25, 0.15, -0.3, -0.15],
        f"{MUG_ENV} (MugCleanup_D1)",
        lambda e: [*mug_cleanup.D1_MUG[0], *mug_cleanup.D1_MUG[1]],
    ),
    Row(
        "mug yaw range, D0 and D1 [rad]",
        [0.0, 2 * np.pi, 0.0, 2 * np.pi],
        f"{MUG_ENV} (z_rot)",
        lambda e: [*mug_cleanup.D0_MUG[2], *mug_cleanup.D1_MUG[2]],
    ),
    Row(
        "subtasks 1 (open, drawer), 2 (grasp, mug): end offsets [steps]",
        [10, 20, 10, 20],
        CONFIGS,
        lambda e: [*_offset("mug-cleanup", 0), *_offset("mug-cleanup", 1)],
    ),
    *_shared(MUG_ENV),
]


def _fmt(values: Sequence[float]) -> str:
    return ", ".join(f"{float(v):.6g}" for v in values)


def table(task: str, rows: Sequence[Row]) -> list[str]:
    """The markdown rows of ``task``, read from a freshly reset env."""
    env = cast(world.SuiteTask, make_env(task, render_on_reset=False))
    try:
        env.reset(0)
        lines = [
            f"## {task}",
            "",
            "| quantity | MimicGen | MimicGen's file | ours | match |",
            "|---|---|---|---|---|",
        ]
        for row in rows:
            ours = [float(v) for v in row.ours(env)]
            same = len(ours) == len(row.theirs) and np.allclose(
                ours, row.theirs, rtol=1e-4, atol=1e-6
            )
            verdict = "yes" if same else f"no: {row.why}"
            assert same or row.why, f"{row.quantity}: ours {ours} differs, with no reason given"
            lines.append(
                f"| {row.quantity} | {_fmt(row.theirs)} | {row.source} | {_fmt(ours)} | {verdict} |"
            )
    finally:
        env.close()
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out", type=Path, default=Path("benchmarks/results/robosuite-fidelity.md")
    )
    args = parser.parse_args()
    lines = [
        "# Our robosuite tasks beside MimicGen's definitions",
        "",
        "Command: `python benchmarks/robosuite_fidelity.py`  ",
        f"MimicGen: {MIMICGEN}; file paths below are under `mimicgen/`. Ours: "
        f"{commit_and_date()}, read from the task's compiled model and constants.",
        "",
        *table("coffee", COFFEE),
        "",
        *table("mug-cleanup", MUG_CLEANUP),
        "",
        "kitchen: to come (issue 33).",
        "",
    ]
    write_table(args.out, lines)


if __name__ == "__main__":
    main()
