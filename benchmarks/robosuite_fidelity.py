"""Our robosuite tasks beside MimicGen's own definitions: every dimension, range and check.

    .venv/bin/python benchmarks/robosuite_fidelity.py   # -> results/robosuite-fidelity.md

MimicGen's values are facts read by hand from NVlabs/mimicgen (each row names its file; the
commit is in the table's header) and written here; ours are read from the compiled MuJoCo
model of the task (sizes, joints, masses) or from the task's constants (ranges, checks), so
the table follows the code. A row matches when the numbers agree to 0.01 % (the model's XML
keeps 6 digits); one that does not says why. Needs the ``robosuite`` extra. Coffee only, for now.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
from provenance import commit_and_date, write_table

from demoforge.envs import make_env, task_spec
from demoforge.envs.experts.poses import yaw_of
from demoforge.envs.robosuite_tasks import coffee, world

# NVlabs/mimicgen at the commits read (main, 2024); the lid and drip-plate XMLs only survive
# under the package's earlier name, mimicgen_envs/.
MIMICGEN = "NVlabs/mimicgen (coffee.py bcc9261, composite_body/*.py ea09885, mimicgen_envs 0386e2e)"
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
        lambda e: list(_first_offset()),
    ),
    Row(
        "table: size [m], top [m] (shared)",
        [0.8, 0.8, 0.05, 0.8],
        f"{ENV} (__init__)",
        lambda e: [*world.TABLE_SIZE, world.TABLE_TOP],
    ),
    Row(
        "control frequency [Hz] (shared)",
        [20],
        f"{ENV} (__init__)",
        lambda e: [e._env.control_freq],
    ),
    Row(
        "robot start noise: gaussian, magnitude (shared)",
        [0.02],
        f'{ENV} ("default")',
        lambda e: [world.START_NOISE],
        "drawn from the scene's seed, not robosuite's global RNG: a replay is exact",
    ),
]


def _first_offset() -> tuple[int, int]:
    spec = task_spec("coffee").hand_spec
    assert spec is not None
    return spec.subtask_ends[0].offset_range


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
        "mug-cleanup and kitchen: to come (issue 33).",
        "",
    ]
    write_table(args.out, lines)


if __name__ == "__main__":
    main()
