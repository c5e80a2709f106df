import pytest

from demoforge.annotate.text_repair import Recall, correct_recalls

WRONG = Recall(listed=(3000.0, 0.0, 12.5), recorded=(512.34, -30.46, 120.04))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("at (3000.0, 0.0, 12.5) mm", "at (512.3, -30.5, 120.0) mm"),
        ("at [3000, 0, 12] mm", "at [512, -30, 120] mm"),  # 12.5 written to no decimals
        ("x=3000, y=0, z=12.5.", "x=512, y=-30, z=120.0."),
        ('{"x": 3000.00, "y": -0.0, "z": 12.50}', '{"x": 512.34, "y": -30.5, "z": 120.04}'),
        ("t 40: 40, 3000.0, 0.0, 12.5, 0.0, 0.0", "t 40: 40, 512.3, -30.5, 120.0, 0.0, 0.0"),
    ],
)
def test_a_listed_triple_is_written_as_the_recorded_one(text: str, expected: str) -> None:
    assert correct_recalls(text, [WRONG]) == expected


@pytest.mark.parametrize(
    "text",
    [
        "no numbers at all",
        "at (3000.0, 0.0, 13.5) mm",  # another triple
        "at 3000.0 mm, then 0.0 and 12.5",  # not three in a row
        "at (3000.0, 0.0) and 12.5",  # the third is not joined by a comma
        "v13000.0, 0.0, 12.5",  # 3000.0 is part of another token
    ],
)
def test_anything_else_is_left_as_written(text: str) -> None:
    assert correct_recalls(text, [WRONG]) == text


def test_each_number_belongs_to_one_triple_and_negative_zero_is_zero() -> None:
    rotation = Recall(listed=(0.0, 0.0, 0.0), recorded=(-0.04, 0.0, 90.0))
    position = Recall(listed=(3000.0, 0.0, 0.0), recorded=(500.0, 0.0, 100.0))
    text = "3000, 0, 0, 0, 0, 0"  # a trajectory row's six: position, then rotation
    assert correct_recalls(text, [rotation, position]) == "500, 0, 100, 0, 0, 90"
    assert correct_recalls("(0.0, 0.0, 0.0)", [rotation]) == "(0.0, 0.0, 90.0)"
