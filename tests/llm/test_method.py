"""F and G (paper §III-B) over a real HTTP client against the fake server.

The ``solve`` responder answers our own prompts by rule; scripted replies inject the
failures the method must survive: wrong poses, out-of-range timesteps, garbage, NaN.
"""

from __future__ import annotations

import base64
import io
import json
import math
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import typer.main
from PIL import Image

from demoforge import cli
from demoforge.annotate.base import SourceRef
from demoforge.annotate.llm import DEFAULT_MAX_IMAGES, AnnotationFailed, LLMAnnotator
from demoforge.core.annotation import AdaptationKind
from demoforge.data.hdf5_layout import read_demo
from demoforge.envs import make_env
from demoforge.geometry.llm_units import pose_to_llm
from demoforge.llm import LLMConfig
from demoforge.llm.client import LLMClient
from demoforge.llm.errors import LLMResponseError
from demoforge.retarget.base import RetargetError, validate_key_poses
from demoforge.retarget.llm import LLMRetargeter

from .fake_openai import RESPONDERS, FakeOpenAIServer, ok, ok_json, request_texts

Config = Callable[..., LLMConfig]
SourceFile = Callable[[str, int], Path]


@pytest.fixture
def solving(fake: FakeOpenAIServer) -> FakeOpenAIServer:
    fake.responder = RESPONDERS["solve"]()
    return fake


@pytest.fixture
def stack_demo(source_file: SourceFile) -> Any:
    return read_demo(source_file("stack", 0), 0)


def _annotator(llm_config: Config, **kw: Any) -> tuple[LLMAnnotator, Any]:
    demo_home = kw.pop("home")
    from demoforge.annotate.llm import LLMAnnotatorConfig

    client = LLMClient(llm_config())
    return LLMAnnotator(
        client, "Stack the green block on the blue one.", demo_home, LLMAnnotatorConfig(**kw)
    ), client


def _images(body: dict[str, Any]) -> list[np.ndarray]:
    images = []
    for message in body["messages"]:
        if isinstance(message["content"], list):
            for part in message["content"]:
                if part.get("type") == "image_url":
                    data = part["image_url"]["url"].split(",", 1)[1]
                    images.append(np.asarray(Image.open(io.BytesIO(base64.b64decode(data)))))
    return images


def test_f_two_queries_on_the_wire(
    solving: FakeOpenAIServer, llm_config: Config, stack_demo: Any
) -> None:
    annotator, client = _annotator(llm_config, home=stack_demo.eef_pose(0).rotation)
    annotation = annotator.annotate(
        stack_demo, SourceRef("stack.hdf5", 0), np.random.default_rng(0)
    )
    q1, q2 = (r.body for r in solving.chat_requests)
    assert q1["response_format"]["json_schema"]["name"] == "keyframes"
    assert q2["response_format"]["json_schema"]["name"] == "annotation"
    first, last = _images(q1)
    np.testing.assert_array_equal(first, stack_demo.images["overview"][0])
    np.testing.assert_array_equal(last, stack_demo.images["overview"][-1])
    assert 1 <= len(_images(q2)) <= 8
    assert len(q2["messages"]) == 2  # a fresh conversation: system + user, no history
    assert "mm" in q1["messages"][0]["content"] and "degrees" in q1["messages"][0]["content"]
    kinds = [k.rule.kind for k in annotation.key_poses]
    assert kinds[0] is AdaptationKind.START_POSE
    assert [k.rule.object for k in annotation.key_poses[1:3]] == ["blue_block", "goal_region"]
    assert annotation.provenance.annotator == "llm" and annotation.provenance.model == "gpt-4o"
    assert annotation.provenance.prompt_version == "keyframes-1+annotation-2"
    for key in annotation.key_poses:  # every pose is the recorded one
        np.testing.assert_allclose(key.pose[:3], stack_demo.eef_poses[key.timestep, :3])
    assert client.usage.calls == 2


def _annotation_reply(demo: Any, keys: list[tuple[int, list[float]]]) -> dict[str, Any]:
    return {
        "reasoning": "r",
        "description": "d",
        "key_poses": [
            {
                "timestep": t,
                "position_mm": dict(zip("xyz", mm, strict=True)),
                "rotation_deg": {"x": 0, "y": 0, "z": 0},
                "gripper": "open",
                "objects": ["blue_block"],
                "rule": {"kind": "follow_object", "object": "blue_block", "text": ""},
            }
            for t, mm in keys
        ],
    }


def test_f_shows_at_most_max_images_spread_over_the_selection(
    fake: FakeOpenAIServer, llm_config: Config, stack_demo: Any
) -> None:
    fake.responder = RESPONDERS["solve"]()
    fake.push(ok_json({"reasoning": "r", "timesteps": list(range(10, 110, 10))}))
    annotator, _ = _annotator(llm_config, home=stack_demo.eef_pose(0).rotation, max_images=3)
    annotator.annotate(stack_demo, SourceRef("s", 0), np.random.default_rng(0))
    shown = _images(fake.chat_requests[1].body)
    assert len(shown) == 3
    text = "\n".join(request_texts(fake.chat_requests[1].body))
    object_rows = [r for r in text.splitlines() if r.startswith('{"t"') and "ee_mm" not in r]
    assert [json.loads(r)["t"] for r in object_rows] == list(range(10, 110, 10))  # every one
    for image, t in zip(shown, (10, 50, 100), strict=True):  # first, middle, last selected
        np.testing.assert_array_equal(image, stack_demo.images["overview"][t])
    commands = typer.main.get_command(cli.app).commands  # type: ignore[attr-defined]
    for name in ("generate", "annotate"):  # the command line's default is F's
        (option,) = [p for p in commands[name].params if p.name == "llm_images"]
        assert option.default == DEFAULT_MAX_IMAGES


def test_f_repairs_wrong_poses_and_adds_endpoints(
    fake: FakeOpenAIServer, llm_config: Config, stack_demo: Any
) -> None:
    far = [3000.0, 0.0, 0.0]  # 3 m away from anything recorded
    fake.push(
        ok_json({"reasoning": "r", "timesteps": [10, 40]}),
        ok_json(_annotation_reply(stack_demo, [(40, far)])),
    )
    annotator, _ = _annotator(llm_config, home=stack_demo.eef_pose(0).rotation)
    annotation = annotator.annotate(stack_demo, SourceRef("s", 0), np.random.default_rng(0))
    assert annotation.timesteps == (0, 40, len(stack_demo) - 1)
    np.testing.assert_allclose(annotation.key_poses[1].pose[:3], stack_demo.eef_poses[40, :3])
    assert annotation.provenance.options["replaced_poses"] == [40]
    assert annotation.provenance.options["added_poses"] == [0, len(stack_demo) - 1]


def test_f_repairs_a_wrongly_recalled_pose_in_the_text_g_reads(
    fake: FakeOpenAIServer, llm_config: Config, stack_demo: Any
) -> None:
    home = stack_demo.eef_pose(0).rotation
    reply = _annotation_reply(stack_demo, [(40, [3000.0, 0.0, 0.0])])
    reply["description"] = "The gripper closes on the blue block at (3000.0, 0.0, 0.0) mm."
    reply["key_poses"][0]["rule"]["text"] = "grasp at x=3000, y=0, z=0, on the blue block"
    fake.push(
        ok_json({"reasoning": "r", "timesteps": [10, 40]}),
        ok_json(reply),
        ok_json(_retarget_reply(3)),
    )
    annotator, client = _annotator(llm_config, home=home)
    annotation = annotator.annotate(stack_demo, SourceRef("s", 0), np.random.default_rng(0))
    env = make_env("stack")
    first = env.reset(7)
    env.close()
    LLMRetargeter(client, "Stack.", home).retarget(annotation, stack_demo, first)
    g_reads = "\n".join(request_texts(fake.chat_requests[-1].body))
    x, y, z = pose_to_llm(stack_demo.eef_pose(40), home).position_mm
    assert f"at ({x:.1f}, {y:.1f}, {z:.1f}) mm." in g_reads  # the description
    assert f"grasp at x={x:.0f}, y={y:.0f}, z={z:.0f}, on" in g_reads  # the rule's text
    assert "3000" not in g_reads
    assert annotation.provenance.options["replaced_poses"] == [40]


def test_f_rejects_and_retries_out_of_range_and_garbage(
    fake: FakeOpenAIServer, llm_config: Config, stack_demo: Any
) -> None:
    fake.responder = RESPONDERS["solve"]()
    fake.push(
        ok_json(
            {"reasoning": "r", "timesteps": [5, 99999]}
        ),  # attempt 1, query 1: outside the demo
        ok("not json at all"),
    )  # attempt 2, query 1: garbage
    annotator, _ = _annotator(llm_config, home=stack_demo.eef_pose(0).rotation, max_attempts=3)
    annotation = annotator.annotate(stack_demo, SourceRef("s", 0), np.random.default_rng(0))
    assert annotation.provenance.options["attempt"] == 3
    fake.responder = RESPONDERS["garbage"]()
    with pytest.raises(AnnotationFailed, match="no usable LLM annotation in 2 attempts.*not JSON"):
        _annotator(llm_config, home=stack_demo.eef_pose(0).rotation, max_attempts=2, every=6)[
            0
        ].annotate(stack_demo, SourceRef("s", 0), np.random.default_rng(1))


def _cached_texts(cache: Path) -> list[str]:
    return [json.loads(p.read_text())["raw_text"] for p in cache.rglob("*.json")]


def test_f_retries_a_nan_pose_and_never_serves_a_rejected_reply_again(
    fake: FakeOpenAIServer, llm_config: Config, stack_demo: Any, tmp_path: Path
) -> None:
    fake.responder = RESPONDERS["solve"]()
    nan_pose = _annotation_reply(stack_demo, [(40, [math.nan, 0.0, 0.0])])
    fake.push(
        ok_json({"reasoning": "r", "timesteps": [5, 99999]}),  # attempt 1: outside the demo
        ok_json({"reasoning": "r", "timesteps": [10, 40]}),  # attempt 2: fine ...
        ok(json.dumps(nan_pose)),  # ... then a pose with NaN (JSON as Python writes it)
    )
    annotator, _ = _annotator(llm_config, home=stack_demo.eef_pose(0).rotation, max_attempts=3)
    annotation = annotator.annotate(stack_demo, SourceRef("s", 0), np.random.default_rng(0))
    assert annotation.provenance.options["attempt"] == 3
    assert np.isfinite(np.stack([k.pose for k in annotation.key_poses])).all()
    cached = _cached_texts(tmp_path / "llm-cache")
    assert len(cached) == 3  # attempt 2's query 1 and attempt 3's two replies
    assert not any("99999" in text or "NaN" in text for text in cached)


def test_a_reply_rejected_after_parsing_leaves_the_cache(
    fake: FakeOpenAIServer, llm_config: Config, stack_demo: Any, tmp_path: Path
) -> None:
    fake.push(ok_json({"reasoning": "r", "timesteps": [99999]}))
    annotator, _ = _annotator(llm_config, home=stack_demo.eef_pose(0).rotation, max_attempts=1)
    with pytest.raises(AnnotationFailed, match="outside the demo"):
        annotator.annotate(stack_demo, SourceRef("s", 0), np.random.default_rng(0))
    assert _cached_texts(tmp_path / "llm-cache") == []


def _retarget_setup(
    solving: FakeOpenAIServer, llm_config: Config, demo: Any
) -> tuple[Any, Any, Any]:
    annotator, client = _annotator(llm_config, home=demo.eef_pose(0).rotation)
    annotation = annotator.annotate(demo, SourceRef("s", 0), np.random.default_rng(0))
    env = make_env("stack")
    first = env.reset(7)
    env.close()
    return annotation, LLMRetargeter(client, "Stack.", demo.eef_pose(0).rotation), first


def test_g_one_call_per_scene_with_both_images(
    solving: FakeOpenAIServer, llm_config: Config, stack_demo: Any
) -> None:
    annotation, retargeter, first = _retarget_setup(solving, llm_config, stack_demo)
    result = retargeter.retarget(annotation, stack_demo, first)
    body = solving.chat_requests[-1].body
    assert body["response_format"]["json_schema"]["name"] == "retarget"
    new_image, demo_first, demo_last = _images(body)
    np.testing.assert_array_equal(new_image, first.images["overview"])
    np.testing.assert_array_equal(demo_last, stack_demo.images["overview"][-1])
    grasp = result.key_poses[1, :3]  # follows the blue block to its new place
    moved = (
        first.object_poses["blue_block"].position
        - stack_demo.scene.object_poses["blue_block"].position
    )
    np.testing.assert_allclose(
        grasp, annotation.key_poses[1].pose[:3] + moved, atol=2e-4
    )  # mm rounding
    validate_key_poses(result.key_poses, annotation, make_env("stack").spec.workspace)


def _retarget_reply(n: int, **override: Any) -> dict[str, Any]:
    keys = [
        {
            "index": i,
            "position_mm": {"x": 0.0, "y": 0.0, "z": 100.0},
            "rotation_deg": {"x": 0, "y": 0, "z": 0},
        }
        for i in range(n)
    ]
    for index, pos in override.items():
        keys[int(index.removeprefix("k"))]["position_mm"] = pos
    return {"reasoning": "r", "key_poses": keys}


def test_g_invalid_answers_never_reach_the_robot(
    solving: FakeOpenAIServer, llm_config: Config, stack_demo: Any
) -> None:
    annotation, retargeter, first = _retarget_setup(solving, llm_config, stack_demo)
    n = len(annotation.key_poses)
    workspace = make_env("stack").spec.workspace
    solving.push(ok_json(_retarget_reply(n - 1)))
    with pytest.raises(RetargetError, match="expected each of 0"):
        retargeter.retarget(annotation, stack_demo, first)
    solving.push(ok_json(_retarget_reply(n, k1={"x": 3000.0, "y": 0.0, "z": 0.0})))
    result = retargeter.retarget(annotation, stack_demo, nudged(first))
    with pytest.raises(RetargetError, match="key pose 1 .* outside the workspace"):
        validate_key_poses(result.key_poses, annotation, workspace)
    solving.push(ok(json.dumps(_retarget_reply(n, k2={"x": math.nan, "y": 0.0, "z": 0.0}))))
    with pytest.raises(LLMResponseError, match="key_poses.2.position_mm.x: .*finite"):
        retargeter.retarget(annotation, stack_demo, nudged(first, 1))
    cached = " ".join(_cached_texts(Path(retargeter.client.config.resolved_cache_dir())))
    assert "NaN" not in cached and "3000.0" in cached  # outside the workspace: G's answer stands


def nudged(first: Any, shift: int = 0) -> Any:
    """The same scene nudged, so the reply cache cannot answer the call."""
    from demoforge.core import Observation, Pose

    moved = {
        k: Pose(v.position + [0.0, 0.001 * (shift + 1), 0.0], v.rotation)
        for k, v in first.object_poses.items()
    }
    return Observation(first.step, first.eef_pose, first.gripper_width, moved, first.images)


# -- the command line, as a user runs it against a server -------------------------------------


def _generate(source: Path, out: Path, url: str, *extra: str) -> subprocess.CompletedProcess[str]:
    cmd = [
        sys.executable,
        "-m",
        "demoforge",
        "generate",
        "--task",
        "stack",
        "--source",
        str(source),
        "--out",
        str(out),
        "--annotator",
        "llm",
        "--llm",
        "gpt-4o",
        "--llm-base-url",
        url,
        *extra,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_generate_with_the_llm_counts_calls_tokens_and_cost(
    solving: FakeOpenAIServer, source_file: SourceFile, tmp_path: Path
) -> None:
    result = _generate(
        source_file("stack", 0), tmp_path / "run", solving.base_url, "--num-demos", "20"
    )
    assert result.returncode == 0, result.stderr
    stats = json.loads((tmp_path / "run" / "stats.json").read_text())
    assert stats["successes"] == 20
    llm = stats["llm"]
    assert llm["calls"] == len(solving.chat_requests) >= 20 + 2  # G per attempt + F per annotation
    assert llm["prompt_tokens"] > 0 and llm["completion_tokens"] > 0 and llm["cost_usd"] > 0
    assert "LLM:" in result.stdout
    assert "sk-test-SECRET123" not in "".join(
        p.read_text() for p in (tmp_path / "run").rglob("*.json")
    )


def test_compiled_retargeting_calls_no_llm_per_scene_and_the_run_prices_f(
    solving: FakeOpenAIServer, source_file: SourceFile, tmp_path: Path
) -> None:
    result = _generate(
        source_file("stack", 0),
        tmp_path / "run",
        solving.base_url,
        "--num-demos",
        "3",
        "--retarget",
        "compiled",
        "--bandit",
        "cost-aware",
    )
    assert result.returncode == 0, result.stderr
    stats = json.loads((tmp_path / "run" / "stats.json").read_text())
    assert stats["llm"]["calls"] == 2 * stats["first_try"]["attempts"]  # F only
    journal = [json.loads(line) for line in (tmp_path / "run" / "journal.jsonl").open()]
    for record in journal:  # F's share of each attempt is journaled apart
        f = record["extra"].get("annotation_llm")
        assert (f is not None) == (record["kind"] == "new")
        assert f is None or (f["calls"] == 2 and f["cost_usd"] > 0)
    cost = stats["cost"]
    assert cost["rule"] == "cost-aware" and cost["hour_price_usd"] == 0.05
    assert cost["annotation_cost_rollouts"] > 0
    per_success = cost["per_success_usd"]
    assert per_success["llm"] > 0 and per_success["rollouts"] > 0
    assert per_success["total"] == pytest.approx(per_success["llm"] + per_success["rollouts"])
    assert "cost per success: $" in result.stdout


def test_half_garbage_completes_and_saves_no_bad_demo(
    fake: FakeOpenAIServer, source_file: SourceFile, tmp_path: Path
) -> None:
    fake.responder = RESPONDERS["half-garbage"]()
    result = _generate(source_file("stack", 0), tmp_path / "run", fake.base_url, "--num-demos", "8")
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    stats = json.loads((tmp_path / "run" / "stats.json").read_text())
    assert stats["successes"] == 8 and stats["attempts"] > 8
    journal = [json.loads(x) for x in (tmp_path / "run" / "journal.jsonl").read_text().splitlines()]
    unmade = [r for r in journal if (r["failure"] or "").startswith("annotation:")]
    assert stats["annotation_failures"] == len(unmade) and stats["failures"]["annotation"] == len(
        unmade
    )
    assert stats["attempts"] == len(journal) - len(unmade)  # rollouts only
    assert sum(stats["failures"].values()) == stats["attempts"] - 8 + len(unmade)
    replay = subprocess.run(
        [
            sys.executable,
            "-m",
            "demoforge",
            "replay",
            str(tmp_path / "run" / "demos.hdf5"),
            "--task",
            "stack",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert replay.returncode == 0 and "8 of 8 demos replay to success" in replay.stdout


def test_only_garbage_stops_by_itself_keeping_nothing_half(
    fake: FakeOpenAIServer, source_file: SourceFile, tmp_path: Path
) -> None:
    fake.responder = RESPONDERS["garbage"]()
    result = _generate(source_file("stack", 0), tmp_path / "run", fake.base_url, "--num-demos", "5")
    assert result.returncode == 1
    assert "Traceback" not in result.stderr + result.stdout
    assert "no usable annotation 10 times in a row" in " ".join(result.stdout.split())
    assert not (tmp_path / "run" / "demos.hdf5").exists()
    assert json.loads((tmp_path / "run" / "stats.json").read_text())["successes"] == 0


def test_llm_check_against_an_unreachable_url() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens here once the socket closes
    start = time.monotonic()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "demoforge",
            "llm-check",
            "--llm-base-url",
            f"http://127.0.0.1:{port}/v1",
            "--llm-timeout",
            "3",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert time.monotonic() - start < 3 + 10
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "error:" in lines[0] and f"127.0.0.1:{port}" in lines[0]
    assert "Traceback" not in result.stderr


def test_the_feed_forward_agent_on_g_asks_once_per_episode(
    solving: FakeOpenAIServer, source_file: SourceFile, tmp_path: Path
) -> None:
    """``evaluate --agent ff --retarget llm``: the paper's feed-forward agent, G per scene."""
    from demoforge.generate.config import GenerateConfig
    from demoforge.generate.loop import generate

    run = tmp_path / "run"
    generate(GenerateConfig(task="stack", source=source_file("stack", 0), out=run, num_demos=2))
    episodes = 3
    cmd = [sys.executable, "-m", "demoforge", "evaluate", "--task", "stack", "--agent", "ff",
           "--annotations", str(run), "--episodes", str(episodes), "--retarget", "llm",
           "--llm-base-url", solving.base_url, "--json"]  # fmt: skip
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    retargets = [
        r
        for r in solving.chat_requests
        if r.body["response_format"]["json_schema"]["name"] == "retarget"
    ]
    assert len(retargets) == len(solving.chat_requests) == episodes  # G alone, once a scene
    assert report["llm_usage"]["calls"] == episodes
    assert [e["log"]["retarget"] for e in report["episodes"]] == ["llm"] * episodes
    assert report["mean"] == 1.0  # the solver's G places the blocks right
    shown = {_images(r.body)[0].tobytes() for r in retargets}
    assert len(shown) == episodes  # each call shows its own scene's first image


def test_retargeting_by_g_needs_a_plan_and_images(
    solving: FakeOpenAIServer, source_file: SourceFile, tmp_path: Path
) -> None:
    from dataclasses import replace

    from demoforge.data.hdf5_layout import iter_demos
    from demoforge.data.sources import write_source_dataset
    from demoforge.generate.config import GenerateConfig
    from demoforge.generate.loop import generate

    blind = tmp_path / "blind.hdf5"
    demos = [replace(d, images={}) for d in iter_demos(source_file("stack", 0))]
    write_source_dataset(blind, "stack", demos, 0)
    run = tmp_path / "run"
    generate(GenerateConfig(task="stack", source=blind, out=run, num_demos=1))
    base = [sys.executable, "-m", "demoforge", "evaluate", "--task", "stack", "--episodes", "1",
            "--retarget", "llm", "--llm-base-url", solving.base_url]  # fmt: skip
    for extra, message in [
        (["--agent", "il", "--policy", str(tmp_path)], "--retarget llm is for --agent ff"),
        (["--agent", "ff", "--annotations", str(run)], "has none: record the source with"),
    ]:
        result = subprocess.run([*base, *extra], capture_output=True, text=True, timeout=300)
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert not solving.chat_requests
