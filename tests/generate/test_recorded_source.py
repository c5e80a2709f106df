"""Finding a run's source dataset from wherever the run is read."""

from __future__ import annotations

from pathlib import Path

import pytest

from demoforge.generate.store import recorded_source


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A project folder where ``generate --source data/src.hdf5 --out runs/r`` once ran."""
    (tmp_path / "project" / "data").mkdir(parents=True)
    (tmp_path / "project" / "data" / "src.hdf5").write_bytes(b"")
    (tmp_path / "project" / "runs" / "r").mkdir(parents=True)
    return tmp_path / "project"


CONFIG = {"source": "data/src.hdf5", "out": "runs/r"}


def test_from_where_generate_ran_the_path_is_as_recorded(
    project: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(project)
    assert recorded_source(Path("runs/r"), CONFIG) == Path("data/src.hdf5")


def test_from_elsewhere_the_source_is_found_relative_to_the_run(
    project: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(project.parent)
    found = recorded_source(project / "runs" / "r", CONFIG)
    assert found is not None and found.resolve() == (project / "data" / "src.hdf5").resolve()


def test_moved_together_the_pair_is_still_found(
    project: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    moved = project.rename(project.parent / "moved")
    monkeypatch.chdir(moved.parent)
    found = recorded_source(moved / "runs" / "r", CONFIG)
    assert found is not None and found.resolve() == (moved / "data" / "src.hdf5").resolve()


def test_a_source_found_nowhere_is_named_as_recorded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert recorded_source(tmp_path / "r", CONFIG) == Path("data/src.hdf5")
    assert recorded_source(tmp_path / "r", {"out": "r"}) is None
    absolute = {"source": str(tmp_path / "nowhere.hdf5"), "out": "r"}
    assert recorded_source(tmp_path / "r", absolute) == tmp_path / "nowhere.hdf5"
