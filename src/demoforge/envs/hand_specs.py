"""The hand annotation of each built-in task (see :mod:`demoforge.core.hand_spec`)."""

from __future__ import annotations

from demoforge.core.hand_spec import MIMICGEN_OFFSET, Event, ExpertSpec, Mark


def _stack() -> ExpertSpec:
    # Written for the usual order (blue at the bottom): a hand spec cannot see a flip.
    phases = (
        Mark(Event.CLOSE, "blue_block", 1, MIMICGEN_OFFSET),
        Mark(Event.OPEN, "goal_region", 1, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "green_block", 2, MIMICGEN_OFFSET),
        Mark(Event.END, "goal_region"),
    )
    anchors = (
        Mark(Event.CLOSE, "blue_block"),
        Mark(Event.OPEN, "goal_region"),
        Mark(Event.CLOSE, "green_block", 2),
        Mark(Event.OPEN, "goal_region", 2),
        Mark(Event.END, "goal_region"),
    )
    return ExpertSpec(phases, anchors)


COFFEE_OFFSET = (5, 10)  # MimicGen's own for coffee (its scripts/generate_core_configs.py)


def _coffee() -> ExpertSpec:
    # MimicGen's Coffee: grasp the pod (pod frame), then insert it and close the lid (machine
    # frame). The anchors add the release over the holder and the second close (lid push).
    phases = (
        Mark(Event.CLOSE, "coffee_pod", 1, COFFEE_OFFSET),
        Mark(Event.END, "coffee_machine"),
    )
    anchors = (
        Mark(Event.CLOSE, "coffee_pod"),
        Mark(Event.OPEN, "coffee_machine"),
        Mark(Event.CLOSE, "coffee_machine", 2),
        Mark(Event.END, "coffee_machine"),
    )
    return ExpertSpec(phases, anchors)


def _mug_cleanup() -> ExpertSpec:
    # MimicGen's MugCleanup (its MG_MugCleanup and scripts/generate_core_configs.py): open the
    # drawer, grasp the mug (mug frame), then place it and close the drawer, the first and the
    # last relative to MimicGen's "drawer" object, the drawer's fixed root body: our cabinet.
    # Offsets (10, 20) both, as MimicGen's.
    phases = (
        Mark(Event.OPEN, "cabinet", 1, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "mug", 2, MIMICGEN_OFFSET),
        Mark(Event.END, "cabinet"),
    )
    anchors = (
        Mark(Event.CLOSE, "drawer_handle"),
        Mark(Event.OPEN, "cabinet"),
        Mark(Event.CLOSE, "mug", 2),
        Mark(Event.OPEN, "cabinet", 2),
        Mark(Event.CLOSE, "cabinet", 3),
        Mark(Event.END, "cabinet"),
    )
    return ExpertSpec(phases, anchors)


def _kitchen() -> ExpertSpec:
    # MimicGen's Kitchen, its seven subtasks: switch on (button frame), grasp the pot (pot
    # frame), put it on the stove (stove frame), grasp the bread (bread frame), drop it into
    # the pot and grasp the pot again (pot frame: where the pot stands on the stove when the
    # subtask starts, as MimicGen plans each subtask), serve it (serving region frame),
    # switch off (button frame). The switch is pushed with a closed hand: the first open
    # ends the push.
    phases = (
        Mark(Event.OPEN, "button", 1, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "pot", 2, MIMICGEN_OFFSET),
        Mark(Event.OPEN, "stove", 2, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "bread", 3, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "pot", 4, MIMICGEN_OFFSET),
        Mark(Event.OPEN, "serving_region", 4, MIMICGEN_OFFSET),
        Mark(Event.END, "button"),
    )
    anchors = (
        Mark(Event.CLOSE, "button"),
        Mark(Event.OPEN, "button"),
        Mark(Event.CLOSE, "pot", 2),
        Mark(Event.OPEN, "stove", 2),
        Mark(Event.CLOSE, "bread", 3),
        Mark(Event.OPEN, "stove", 3),
        Mark(Event.CLOSE, "stove", 4),
        Mark(Event.OPEN, "serving_region", 4),
        Mark(Event.CLOSE, "button", 5),
        Mark(Event.END, "button"),
    )
    return ExpertSpec(phases, anchors)


PICK_PLACE = ExpertSpec(
    (Mark(Event.CLOSE, "green_block", 1, MIMICGEN_OFFSET), Mark(Event.END, "goal_region")),
    # anchors at the grasp and at the release, as the stack specs have; a demo that holds the
    # block at a goal in the air never lets go
    (
        Mark(Event.CLOSE, "green_block"),
        Mark(Event.OPEN, "goal_region", optional=True),
        Mark(Event.END, "goal_region"),
    ),
)
STACK = _stack()
COFFEE = _coffee()
MUG_CLEANUP = _mug_cleanup()
KITCHEN = _kitchen()
