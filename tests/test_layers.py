"""Imports run one way: each stage imports only the stages below it, and no folder has a loop.

Every ``import`` in the package counts, the ones inside functions too: a lazy import that
runs back up still ties the stages together.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "demoforge"
# Lowest first. The first four are leaves any stage may use.
STAGES = ("errors", "text", "compat", "plugins", "core", "geometry", "envs", "data", "llm",
          "annotate", "retarget", "perception", "robot", "generate", "policy", "report",
          "cli", "__main__")  # fmt: skip


def _module(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports() -> dict[str, set[str]]:
    """Each module's demoforge imports (modules, and ``from package import module`` too)."""
    found: dict[str, set[str]] = defaultdict(set)
    modules = {_module(p) for p in PACKAGE.rglob("*.py")}
    for path in PACKAGE.rglob("*.py"):
        here = _module(path)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("demoforge"):
                assert node.module is not None
                found[here].add(node.module)
                found[here] |= {f"{node.module}.{a.name}" for a in node.names} & modules
            elif isinstance(node, ast.Import):
                found[here] |= {a.name for a in node.names if a.name.startswith("demoforge")}
    return found


def _stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "demoforge"


def test_every_import_runs_down_the_stages() -> None:
    upward = sorted(
        f"{module} imports {target}"
        for module, targets in _imports().items()
        for target in targets
        if _stage(target) in STAGES
        and _stage(module) in STAGES
        and STAGES.index(_stage(target)) > STAGES.index(_stage(module))
    )
    assert not upward, "\n".join(upward)


def test_no_folder_has_an_import_loop() -> None:
    graph = _imports()

    def loop_from(start: str) -> list[str] | None:
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in graph.get(node, ()):
                if nxt == start and len(path) > 1:
                    return [*path, start]
                if nxt not in seen and nxt.startswith(start.rsplit(".", 1)[0]):
                    seen.add(nxt)
                    stack.append((nxt, [*path, nxt]))
        return None

    loops = [loop for m in sorted(graph) if (loop := loop_from(m))]
    assert not loops, "\n".join(" -> ".join(loop) for loop in loops)


def test_policy_and_report_read_generate_only_through_its_run_folder_reader() -> None:
    reaching = sorted(
        f"{module} imports {target}"
        for module, targets in _imports().items()
        if _stage(module) in ("policy", "report")
        for target in targets
        if _stage(target) == "generate" and target != "demoforge.generate.store"
    )
    assert not reaching, "\n".join(reaching)
