"""Our robosuite tasks beside MimicGen's own definitions: every dimension, range and check.

    .venv/bin/python benchmarks/robosuite_fidelity.py   # -> results/robosuite-fidelity.md

MimicGen's values are facts read by hand from NVlabs/mimicgen (each row names its file; the
commit is in the table's header) and written here; ours are read from the compiled MuJoCo
model of the task (sizes, joints, masses) or from the task's constants (ranges, checks), so
the table follows the code. A row matches when the numbers agree to 0.01 % (the model's XML
keeps 6 digits); one that does not says why. Needs the ``robosuite`` extra. Coffee,
mug-cleanup and kitchen.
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
from demoforge.envs.robosuite_tasks import coffee, kitchen, mug_cleanup, world

# NVlabs/mimicgen at the commits read (main, 2024); the lid and drip-plate XMLs only survive
# under the package's earlier name, mimicgen_envs/.
MIMICGEN = (
    "NVlabs/mimicgen (coffee.py bcc9261, composite_body/*.py ea09885, mimicgen_envs 0386e2e; "
    "mug_cleanup.py 9d2a459, shapenet_core/mugs bcc9261 and ea09885); drawer.xml from the forks "
    "helenlu66/mimicgen 26c1ea1 (its slide range) and mingxi-jia/mimicgen 1069e7f, alike but "
    "for the range (−1, 1) and the handle's names (NVlabs' own copy was not in the index read); "
    "kitchen.py ea09885, serving_region.xml ea09885, exps/templates/robosuite/kitchen.json "
    "14fc947; the kitchen's stove, pot and environment from ARISE-Initiative/robosuite-task-zoo "
    "(models/kitchen ae49852, environments/manipulation/kitchen.py 74eab7f), its button from "
    "ARISE-Initiative/robosuite 7b7be22 (the task zoo's own button.xml was not in the index "
    "read)"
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
    why: str = ""  # why ours differs, when it does; beside a match, what still differs around it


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


def _osc_gains(env: world.SuiteTask) -> list[float]:
    """The arm's OSC_POSE kp and damping ratio (robosuite keeps kd = 2 sqrt(kp) ratio)."""
    controller = env._robot.part_controllers["right"]
    kp, kd = float(controller.kp[0]), float(controller.kd[0])
    return [kp, kd / (2.0 * np.sqrt(kp))]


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
            "arm controller: OSC_POSE kp, damping ratio (shared)",
            [150, 1],
            "robosuite's default OSC_POSE (controllers/config/default/parts), which MimicGen's "
            "tasks load",
            _osc_gains,
            "the same gains; ours takes absolute goals, where MimicGen's takes deltas capped "
            "at 5 cm and 0.5 rad a step (kp 150 replaced our earlier 300: it generates at or "
            "above 300 on each of the paper's Table I distributions, panda-stiffness.md)",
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


KITCHEN_ENV = "envs/robosuite/kitchen.py"
ZOO = "robosuite-task-zoo: robosuite_task_zoo/"
ZOO_ENV = f"{ZOO}environments/manipulation/kitchen.py"
STOVE_XML = f"{ZOO}models/kitchen/stove.xml"
POT_PY = f"{ZOO}models/kitchen/pot_object.py"
BUTTON_XML = "robosuite: robosuite/models/assets/objects/button.xml"
SERVING_XML = "models/robosuite/assets/objects/serving_region.xml"
KITCHEN_JSON = "exps/templates/robosuite/kitchen.json"
# the button XML's pad: a cylinder turned by the quaternion (w, x, y, z) 0 0 0.701072 0.713091,
# a half turn about an axis between y and z: its own axis lands 0.97° off y, toward z
_PAD_AXIS = np.array([0.0, 0.701072, 0.713091]) / np.hypot(0.701072, 0.713091)
PAD_TILT = float(np.degrees(np.arcsin(2 * _PAD_AXIS[2] ** 2 - 1)))  # z of the turned axis


def _over_table(env: world.SuiteTask, body: str) -> list[float]:
    return [env.body_pose(body).position[2] - world.TABLE_TOP]


def _in_button(env: world.SuiteTask, geom: str) -> list[float]:
    """``geom``'s centre over the button's origin, with the switch at 0 rad [m]."""
    model = env.sim.model
    return [*(model.body_pos[_body(env, "switch")] + model.geom_pos[model.geom_name2id(geom)])]


def _pad_tilt(env: world.SuiteTask) -> list[float]:
    """The pad's axis off the button's y, toward z [deg] (with the switch at 0 rad)."""
    model = env.sim.model
    w, x, y, z = model.geom_quat[model.geom_name2id("switch_pad")]
    axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    return [float(np.degrees(np.arcsin(abs(axis[2]))))]


def _pot_density(env: world.SuiteTask) -> float:
    model = env.sim.model
    pot = _body(env, "pot")
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == pot and model.geom_contype[g]]
    volume = sum(8 * np.prod(model.geom_size[g]) for g in geoms)
    return float(model.body_mass[pot] / volume)


def _hinge(env: world.SuiteTask) -> list[float]:
    """The switch's hinge: axis, height over the button's origin [m]."""
    model = env.sim.model
    joint = model.joint_name2id("switch_hinge")
    height = model.body_pos[_body(env, "switch")][2] + model.jnt_pos[joint][2]
    return [*model.jnt_axis[joint], height]


def _ranges(placement: kitchen.Placement) -> list[float]:
    return [v for pair in placement for v in pair]


def _ranges_origin(env: world.SuiteTask) -> list[float]:
    """Where the placement ranges' (0, 0) lies in front of the robot's base [m] (along x)."""
    base = env.sim.model.body_pos[env.sim.model.body_name2id("robot0_base")]
    return [kitchen.TABLE_SHIFT - base[0]]


def _stove_on_after(env: world.SuiteTask) -> list[float]:
    """Steps after the switch reaches ``SWITCH_ON`` until the story counts the stove on."""
    return [0.0 if kitchen.KitchenStory().advance(kitchen.SWITCH_ON, False).stove_on else 1.0]


POT_BOXES = {  # ours → the task zoo's (pot_object.py's body_<i>, handle_<side>_1)
    "pot_floor": ("body_0", (0, 0, 0.0025), (0.06 - 0.01 - 0.007, 0.06 - 0.007, 0.005)),
    "pot_wall_0": ("body_1", (0, -0.06, 0.035 - 0.0025), (0.06 + 0.007 - 0.01, 0.007, 0.035)),
    "pot_wall_1": ("body_2", (0, 0.06, 0.035 - 0.0025), (0.06 + 0.007 - 0.01, 0.007, 0.035)),
    "pot_wall_2": ("body_3", (0.06 - 0.01, 0, 0.035 - 0.0025), (0.007, 0.06 - 0.007, 0.035)),
    "pot_wall_3": ("body_4", (-0.06 + 0.01, 0, 0.035 - 0.0025), (0.007, 0.06 - 0.007, 0.035)),
    "pot_handle_left": ("handle_left_1", (0, 0.06, 2 * 0.035 + 0.007), (0.0275, 0.007, 0.01)),
    "pot_handle_right": ("handle_right_1", (0, -0.06, 2 * 0.035 + 0.007), (0.0275, 0.007, 0.01)),
}
SUBTASK_OBJECTS = ("button", "pot", "stove", "bread", "pot", "serving_region", "button")
KITCHEN_SHIFT_WHY = (
    "the shared 0.8 m table with its top at 0.8 m: MimicGen's kitchen table is 1 m long, which "
    "puts the robot's base 0.1 m further back; the ranges move 0.1 m toward the robot and the "
    "heights follow the top, so everything lies where it did from the arm (row: the ranges' "
    "origin)"
)
KITCHEN: list[Row] = [
    Row(
        "stove, button, serving region: origin over the table [m]",
        [0.895 - 0.9, 0.895 - 0.9, 0.878 - 0.9],
        f"{KITCHEN_ENV} (_hardcoded_z_offsets on the 0.9 m top)",
        lambda e: [_over_table(e, b)[0] for b in ("stove", "button", "serving_region")],
    ),
    Row(
        "stove base: centre, half-size [m]",
        [0, 0, 0, 0.095, 0.095, 0.02],
        STOVE_XML,
        partial(_box, name="stove_base"),
    ),
    Row(
        "burner collision plate: centre, half-size [m]",
        [0, 0, 0.022, 0.095, 0.095, 0.0005],
        f"{STOVE_XML} (collision_burner)",
        partial(_box, name="burner_plate"),
    ),
    Row(
        "burner-on mark: radius, half-height [m]",
        [0.0625, 0.0005],
        f"{STOVE_XML} (site burner_on)",
        lambda e: list(_geom(e, "burner_vis")[:2]),
    ),
    Row(
        "button base: radius, half-height [m]",
        [0.04, 0.02],
        BUTTON_XML,
        lambda e: list(_geom(e, "button_base")[:2]),
    ),
    Row(
        "switch hinge: axis, height over the button's origin [m]",
        [1, 0, 0, 0.03],
        BUTTON_XML,
        _hinge,
    ),
    Row(
        "switch hinge: range [rad], damping, frictionloss",
        [-0.3, 0.3, 0.1, 0.1],
        BUTTON_XML,
        lambda e: [
            *_joint(e, "switch_hinge")[0],
            _joint(e, "switch_hinge")[1],
            e.sim.model.dof_frictionloss[
                e.sim.model.jnt_dofadr[e.sim.model.joint_name2id("switch_hinge")]
            ],
        ],
    ),
    Row(
        "switch: mass [kg], principal inertia [kg·m²]",
        [0.243455, 0.0913751, 0.0521615, 0.043714],
        f"{BUTTON_XML} (inertial)",
        lambda e: [
            e.sim.model.body_mass[_body(e, "switch")],
            *e.sim.model.body_inertia[_body(e, "switch")],
        ],
    ),
    Row(
        "switch lever: centre over the button's origin, half-size [m]",
        [0, 0, 0.05, 0.025, 0.007, 0.025],
        BUTTON_XML,
        lambda e: [*_in_button(e, "switch_lever"), *_geom(e, "switch_lever")],
    ),
    Row(
        "switch pad: centre over the button's origin, radius, half-length [m]",
        [0, 0, 0.08, 0.0325, 0.0125],
        BUTTON_XML,
        lambda e: [*_in_button(e, "switch_pad"), *_geom(e, "switch_pad")[:2]],
    ),
    Row(
        "switch pad: axis off the button's y [deg]",
        [PAD_TILT],
        f"{BUTTON_XML} (quat 0 0 0.701072 0.713091)",
        _pad_tilt,
        "built exactly along y: the XML's 0.97° tilt was not carried over",
    ),
    Row(
        "switch: stove on at or over [rad]",
        [0.0],
        f"{ZOO_ENV} (_post_process)",
        lambda e: [kitchen.SWITCH_ON],
    ),
    Row(
        "switch: start angle, D0 and D1 [rad]",
        [-0.4, -0.3],
        f"{ZOO_ENV} (_setup_references); {KITCHEN_ENV} (Kitchen_D1._reset_internal)",
        lambda e: [e.joint_position("switch_hinge"), -kitchen.SWITCH_RANGE],
        "D0 starts at the hinge's stop as D1 does: the task zoo sets −0.4 when the model is "
        "loaded, 0.1 rad past the lower limit, which the limit pushes back to −0.3",
    ),
    *[
        Row(
            f"pot {ours} ({theirs}): centre, half-size [m]",
            [*centre, *half],
            POT_PY,
            partial(_box, name=ours),
        )
        for ours, (theirs, centre, half) in POT_BOXES.items()
    ],
    Row("pot: density [kg/m³]", [1000.0], POT_PY, lambda e: [_pot_density(e)]),
    Row(
        "pot walls and handles, floor: friction (slide, spin, roll)",
        [0.005, 0.005, 0.0001, 0.0005, 0.005, 0.0001],
        POT_PY,
        lambda e: [
            *e.sim.model.geom_friction[e.sim.model.geom_name2id("pot_wall_0")],
            *e.sim.model.geom_friction[e.sim.model.geom_name2id("pot_floor")],
        ],
    ),
    Row(
        "pot: contact solref; free joint damping",
        [0.02, 1, 0.0005],
        POT_PY,
        lambda e: [
            *e.sim.model.geom_solref[e.sim.model.geom_name2id("pot_wall_0")],
            e.sim.model.dof_damping[e.sim.model.body_dofadr[_body(e, "pot")]],
        ],
    ),
    Row(
        "bread: half-size [m], density [kg/m³]",
        [0.015, 0.025, 0.02, 500.0],
        f"{KITCHEN_ENV} (ingredient_size, BoxObject)",
        lambda e: [
            *_geom(e, "bread_geom"),
            e.sim.model.body_mass[_body(e, "bread")] / np.prod(2 * _geom(e, "bread_geom")),
        ],
    ),
    Row(
        "serving region plate: centre height, half-size [m]",
        [0.022, 0.07, 0.10, 0.001],
        SERVING_XML,
        lambda e: [_box(e, name="serving_plate_vis")[2], *_geom(e, "serving_plate_vis")],
    ),
    Row(
        "sampler radii: bread, pot, stove, button, serving region [m]",
        [np.hypot(0.015, 0.025), 0.015 * np.sqrt(2), 0.1, 0.04, 0.123],
        f"{KITCHEN_ENV} (horizontal_radius); {POT_PY}; robosuite BoxObject",
        lambda e: [kitchen.RADII[n] for n in kitchen.ORDER],
    ),
    Row(
        "start height over the table: D0 pot, D1 pot, bread's centre [m]",
        [0.9 + 0.02 + 0.12 - 0.9, 0.9 - 0.11 + 0.12 - 0.9, 0.01 + 0.02],
        f"{ZOO_ENV}, {KITCHEN_ENV} (z_offset less the bottom_offset: the pot's is −0.12)",
        lambda e: [kitchen.HEIGHTS["pot"], kitchen.HEIGHTS["pot"], kitchen.HEIGHTS["bread"]],
        "placed resting: MimicGen's sampler lets the pot fall from 14 cm in D0 (its bottom "
        "offset is twice its tunnel height, not its underside), 1 cm in D1, the bread 1 cm",
    ),
    Row(
        "success: pot off the serving region, at most, per axis [m]",
        [0.05, 0.10, 0.05],
        f"{KITCHEN_ENV} (_check_success)",
        lambda e: list(kitchen.SERVED),
    ),
    Row(
        "success: steps from the switch at 0 rad to the stove counted on",
        [1],
        f"{KITCHEN_ENV} (_check_success runs before _post_process sets buttons_on)",
        _stove_on_after,
        "the same step: the story is advanced with the step's own switch angle",
    ),
    Row(
        "D0 bread: x range, y range [m], yaw range [rad]",
        [0.05, 0.08, -0.18, -0.12, -np.pi / 2, -np.pi / 2],
        ZOO_ENV,
        lambda e: _ranges(kitchen.D0["bread"]),
    ),
    Row(
        "D0 pot: x range, y range [m], yaw range [rad]",
        [0.175, 0.18, -0.15, -0.13, -0.1, 0.1],
        ZOO_ENV,
        lambda e: _ranges(kitchen.D0["pot"]),
    ),
    Row(
        "D0 stove, button, serving region: x, y [m], yaw [rad] each",
        [0.23, 0.095, 0.0, 0.06, 0.10, np.pi, 0.345, -0.15, 0.0],
        f"{ZOO_ENV} (_load_model: on the table's body)",
        lambda e: [
            v
            for name in ("stove", "button", "serving_region")
            for v in _ranges(kitchen.D0[name])[::2]
        ],
    ),
    *[
        Row(
            f"D1 {name.replace('_', ' ')}: x range, y range [m], yaw range [rad]",
            theirs,
            f"{KITCHEN_ENV} (Kitchen_D1)",
            partial(lambda e, name: _ranges(kitchen.D1[name]), name=name),
        )
        for name, theirs in {
            "bread": [-0.2, 0.0, -0.25, -0.05, -np.pi / 2, np.pi / 2],
            "pot": [0.08, 0.18, -0.2, -0.05, -np.pi / 6, np.pi / 6],
            "stove": [0.06, 0.23, 0.095, 0.25, 0.0, 0.0],
            "button": [-0.2, 0.06, 0.05, 0.2, np.pi, np.pi],
            "serving_region": [0.345, 0.345, -0.2, -0.05, 0.0, 0.0],
        }.items()
    ],
    Row(
        "the ranges' origin in front of the robot's base [m]",
        [-0.2 - (-0.16 - 1.0 / 2)],
        f"{ZOO_ENV} (table_offset); robosuite's base_xpos_offset['table'] for a 1 m table",
        _ranges_origin,
    ),
    Row(
        "table: size [m], centre x [m], top [m]",
        [1.0, 0.8, 0.05, -0.2, 0.9],
        f"{ZOO_ENV} (KitchenEnv.__init__)",
        lambda e: [*world.TABLE_SIZE, 0.0, world.TABLE_TOP],
        KITCHEN_SHIFT_WHY,
    ),
    Row(
        "subtasks 1 to 6: end offsets [steps]",
        [10, 20] * 6,
        f"{CONFIGS}; {KITCHEN_JSON}",
        lambda e: [v for i in range(6) for v in _offset("kitchen", i)],
    ),
    *_shared(KITCHEN_ENV)[1:],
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
            verdict = (f"yes; {row.why}" if row.why else "yes") if same else f"no: {row.why}"
            assert same or row.why, f"{row.quantity}: ours {ours} differs, with no reason given"
            lines.append(
                f"| {row.quantity} | {_fmt(row.theirs)} | {row.source} | {_fmt(ours)} | {verdict} |"
            )
    finally:
        env.close()
    return lines


def _subtask_objects() -> list[str]:
    """The kitchen's subtask frames beside MimicGen's ``object_ref``s, in prose."""
    spec = task_spec("kitchen").hand_spec
    assert spec is not None
    ours = tuple(end.object for end in spec.subtask_ends)
    differ = [
        f"subtask {i + 1}: MimicGen's {theirs}, ours the {mine}"
        for i, (theirs, mine) in enumerate(zip(SUBTASK_OBJECTS, ours, strict=True))
        if theirs != mine
    ]
    head = f"Kitchen subtask frames ({KITCHEN_JSON}, object_ref): {', '.join(SUBTASK_OBJECTS)}."
    if not differ:  # each subtask is planned from the scene when it starts, as MimicGen's
        return [f"{head} Ours are the same (hand spec, envs/hand_specs.py)."]
    return [f"{head} Ours differ in {'; '.join(differ)}."]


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
        *table("kitchen", KITCHEN),
        "",
        *_subtask_objects(),
        "",
    ]
    write_table(args.out, lines)


if __name__ == "__main__":
    main()
