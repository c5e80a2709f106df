"""Every error path of the CLI is one line on stderr and exit code 2: usage errors included."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import typer.main

from demoforge import __version__
from demoforge.cli import app, main

COMMANDS = typer.main.get_command(app).commands  # type: ignore[attr-defined]


def run_main(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``demoforge ARGS`` in this process: (exit code, stdout, stderr)."""
    with pytest.raises(SystemExit) as stop:
        main(args)
        raise SystemExit(0)
    captured = capsys.readouterr()
    return int(stop.value.code or 0), captured.out, captured.err


def assert_one_error_line(result: tuple[int, str, str], pattern: str) -> None:
    code, stdout, stderr = result
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert code == 2, stderr
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: ") and pattern in lines[0], lines[0]
    assert "Traceback" not in stdout + stderr


def _required(name: str) -> list[str]:
    return [
        p.opts[0] if p.param_type_name == "option" else p.name
        for p in COMMANDS[name].params
        if p.required
    ]


def test_every_command_is_covered() -> None:
    assert set(COMMANDS) == set(LIBRARY_ERRORS) | {"tasks"}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_an_unknown_option_is_one_line(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    result = run_main([name, "--no-such-option"], capsys)
    assert_one_error_line(result, "No such option: --no-such-option")
    assert f"see 'demoforge {name} --help'" in result[2]


@pytest.mark.parametrize("name", sorted(n for n in COMMANDS if _required(n)))
def test_a_missing_required_parameter_is_one_line(
    name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert_one_error_line(run_main([name], capsys), "Missing")


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (["generate", "-t", "stack", "-s", "x.hdf5", "-o", "r", "--num-demos", "0"], "--num-demos"),
        (
            ["generate", "-t", "stack", "-s", "x.hdf5", "-o", "r", "-n", "1", "--bandit", "greedy"],
            "'paper' or 'cost-aware'",
        ),
        (
            ["generate", "-t", "stack", "-s", "x.hdf5", "-o", "r", "-n", "1", "--hour-price", "0"],
            "hour_price: Input should be greater than 0",
        ),
        (["record", "--task", "stack", "--out", "x.hdf5", "--num", "many"], "valid integer"),
        (["no-such-command"], "No such command 'no-such-command'"),
        (["train", "--data", "d.hdf5", "--out", "p", "--steps", "-1"], "--steps"),
    ],
)
def test_a_bad_value_or_command_is_one_line(
    args: list[str], pattern: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert_one_error_line(run_main(args, capsys), pattern)


MISSING = "missing.hdf5"
LIBRARY_ERRORS: dict[str, tuple[list[str], str]] = {
    "record": (["--task", "stak", "--out", "x.hdf5"], "Did you mean 'stack'?"),
    "check-task": (["stak"], "Did you mean 'stack'?"),
    "perceive": (["--rgbd", "episode"], "name the objects"),
    "inspect": ([MISSING], "not found"),
    "replay": ([MISSING, "--task", "stack"], "not found"),
    "annotate": (["--source", MISSING, "--out", "a"], "not found"),
    "generate": (["-t", "stack", "-s", MISSING, "-n", "1", "-o", "r"], "not found"),
    "llm-check": (["--llm-base-url", "http://127.0.0.1:9/v1", "--llm-timeout", "1"], "reach"),
    "export": ([MISSING, "--format", "robomimic", "--out", "o"], "not found"),
    "render": ([MISSING, "--out", "o.hdf5"], "not found"),
    "report": (["no-such-run"], "not found"),
    "video": ([MISSING, "--demo", "0"], "not found"),
    "train": (["--data", MISSING, "--out", "p"], "not found"),
    "evaluate": (["--task", "stack", "--agent", "il", "--episodes", "1"], "needs --policy"),
}


@pytest.mark.parametrize("name", sorted(LIBRARY_ERRORS))
def test_a_library_error_is_one_line(
    name: str, capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    args, pattern = LIBRARY_ERRORS[name]
    assert_one_error_line(run_main([name, *args], capsys), pattern)


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_main(["--version"], capsys) == (0, f"demoforge {__version__}\n", "")


def test_bare_command_prints_the_command_list(capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, stderr = run_main([], capsys)
    assert code == 0 and stderr == ""
    assert all(name in stdout for name in COMMANDS)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_names_arguments_as_click_does(
    name: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "200")
    code, page, _ = run_main([name, "--help"], capsys)
    usage = next(line for line in page.splitlines() if "Usage:" in line)
    arguments = [p.name.upper() for p in COMMANDS[name].params if p.param_type_name == "argument"]
    assert code == 0 and "<bool>" not in page
    assert "{" not in usage and all(a in usage for a in arguments), usage


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_no_help_text_is_eaten_as_rich_markup(name: str) -> None:
    """Rich reads ``[m]`` or ``[x,y,z]`` as a style tag and drops it: write ``(m)``, ``\\[``."""
    texts = [COMMANDS[name].help or ""] + [
        getattr(p, "help", None) or "" for p in COMMANDS[name].params
    ]
    assert not [t for t in texts if re.search(r"(?<!\\)\[[a-z]", t)]
