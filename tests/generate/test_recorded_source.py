"""``run.json`` names the run's files relative to the run folder, wherever it is read from."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.generate.store import RunStoreError, recorded_source


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A project folder holding ``data/src.hdf5`` and a ``runs`` folder."""
    (tmp_path / "project" / "data").mkdir(parents=True)
    (tmp_path / "project" / "data" / "src.hdf5").write_bytes(b"")
    (tmp_path / "project" / "runs").mkdir()
    return tmp_path / "project"


def _config(source: Path, out: Path, num_demos: int = 1) -> GenerateConfig:
    return GenerateConfig(task="stack", source=source, out=out, num_demos=num_demos)


def _identity(source: Path, out: Path) -> dict[str, object]:
    return _config(source, out).identity()


def test_the_source_is_recorded_relative_to_the_run_however_it_was_given(
    project: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(project)
    given_relative = _identity(Path("data/src.hdf5"), Path("runs/r"))
    monkeypatch.chdir(project / "data")
    given_from_elsewhere = _identity(Path("src.hdf5"), Path("../runs/r"))
    given_absolute = _identity(project / "data" / "src.hdf5", project / "runs" / "r")
    recorded = {d["source"] for d in (given_relative, given_from_elsewhere, given_absolute)}
    assert recorded == {"../../data/src.hdf5"}
    assert str(project) not in json.dumps(given_absolute)


@pytest.mark.parametrize("working_folder", ["project", "elsewhere", "run"])
def test_the_recorded_source_is_found_from_any_working_folder(
    project: Path, monkeypatch: pytest.MonkeyPatch, working_folder: str
) -> None:
    run = project / "runs" / "r"
    config = _identity(project / "data" / "src.hdf5", run)
    folder = {"project": project, "elsewhere": project.parent, "run": run}[working_folder]
    run.mkdir(exist_ok=True)
    monkeypatch.chdir(folder)
    found = recorded_source(Path("runs/r") if folder == project else run, config)
    assert found is not None and found.resolve() == (project / "data" / "src.hdf5").resolve()


def test_moved_together_the_pair_is_still_found(project: Path) -> None:
    config = _identity(project / "data" / "src.hdf5", project / "runs" / "r")
    moved = project.rename(project.parent / "moved")
    found = recorded_source(moved / "runs" / "r", config)
    assert found is not None and found.resolve() == (moved / "data" / "src.hdf5").resolve()


def test_no_recorded_source_is_none(tmp_path: Path) -> None:
    assert recorded_source(tmp_path / "r", {"out": "r"}) is None
    absolute = {"source": str(tmp_path / "nowhere.hdf5")}
    assert recorded_source(tmp_path / "r", absolute) == tmp_path / "nowhere.hdf5"


def test_a_run_resumes_from_another_folder_after_a_move_and_refuses_another_source(
    source_file: Callable[[str, int], Path],
    project: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    shutil.copy(source_file("stack", 0), project / "data" / "src.hdf5")
    monkeypatch.chdir(project)
    generate(_config(Path("data/src.hdf5"), Path("runs/r")))
    record = project / "runs" / "r" / "run.json"
    assert json.loads(record.read_text())["source"] == "../../data/src.hdf5"
    # runs made before the relative convention named their source absolutely
    legacy = {**json.loads(record.read_text()), "source": str(project / "data" / "src.hdf5")}
    record.write_text(json.dumps(legacy))
    assert generate(_config(Path("data/src.hdf5"), Path("runs/r"), 2), resume=True).complete
    record.write_text(json.dumps({**legacy, "source": "../../data/src.hdf5"}))
    moved = project.rename(project.parent / "moved")
    monkeypatch.chdir(moved / "data")
    resumed = generate(_config(Path("src.hdf5"), Path("../runs/r"), 3), resume=True)
    assert resumed.complete
    shutil.copy(moved / "data" / "src.hdf5", moved / "data" / "other.hdf5")
    with pytest.raises(RunStoreError, match="source: run has '../../data/src.hdf5'"):
        generate(_config(Path("other.hdf5"), Path("../runs/r"), 4), resume=True)
