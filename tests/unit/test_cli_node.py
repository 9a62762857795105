"""`openral node`: refusals before anything is built or any DDS participant exists
(exact codes, path, exit 1), and the process layout a DDS run uses."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.compiler.plan import RuntimePlan, plan_to_json
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions, Override
from openral_cfg.runtime import executor as executor_mod
from openral_cfg.transport.lockstep import tick_of, tick_time
from openral_cfg.transport.node import base_rate, last_tick, processes

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


@pytest.fixture(scope="module")
def plan() -> RuntimePlan:
    compiled = compile_robot("panda_mobile", ROOT / "robots", LaunchOptions(
        enable_octomap=True, enable_octomap_kernel_check=False, enable_object_detector=True),
        scene_given=False, scenes_dir=ROOT / "scenes", require_scene=True)
    assert compiled.plan is not None
    return compiled.plan


@pytest.fixture
def nothing_built(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    built: list[str] = []

    def no_build(*args: Any, **kwargs: Any) -> Any:
        built.append("build")
        raise AssertionError("a refused node must build nothing")

    monkeypatch.setattr(executor_mod, "build", no_build)
    return built


def _node(tmp_path: Path, plan_text: str, *args: str) -> Any:
    path = tmp_path / "plan.json"
    path.write_text(plan_text, encoding="utf-8")
    return runner.invoke(app, ["node", *args, "--plan", str(path), "--robots-dir",
                               str(ROOT / "robots"), "--scenes-dir", str(ROOT / "scenes")])


def test_wrong_plan_hash_is_refused(tmp_path: Path, plan: RuntimePlan,
                                    nothing_built: list[str]) -> None:
    res = _node(tmp_path, plan_to_json(plan), "safety_kernel", "--plan-hash", "0" * 64)
    assert res.exit_code == 1
    assert f"{tmp_path / 'plan.json'}: OR543" in res.output
    assert nothing_built == []


def test_edited_plan_is_refused_like_openral_run(tmp_path: Path, plan: RuntimePlan,
                                                 nothing_built: list[str]) -> None:
    data = json.loads(plan_to_json(plan))
    data["kernel"]["checks"] = ["envelope"]
    res = _node(tmp_path, json.dumps(data), "safety_kernel")
    assert res.exit_code == 1
    assert "OR501" in res.output
    assert nothing_built == []


def test_unknown_and_hosted_kinds_are_refused(tmp_path: Path, plan: RuntimePlan,
                                              nothing_built: list[str]) -> None:
    text = plan_to_json(plan)
    res = _node(tmp_path, text, "sim_sensor_bridge", "--plan-hash", plan.plan_hash)
    assert res.exit_code == 1 and "OR541" in res.output and "openral node mujoco_sim" in res.output
    res = _node(tmp_path, text, "no_such_kind")
    assert res.exit_code == 1 and "OR540" in res.output
    assert nothing_built == []


def test_processes_pair_the_bridge_with_the_simulator(plan: RuntimePlan) -> None:
    layout = [(name, [c.name for c in nodes]) for name, nodes in processes(plan)]
    assert layout[0] == ("mujoco_sim", ["mujoco_sim", "sim_sensor_bridge"])
    assert [n for n, _ in layout[1:]] == [c.kind for c in plan.components[2:]]
    assert base_rate(plan) == 50 and last_tick(4.0, base_rate(plan)) == 200


def test_clock_ticks_round_trip_exactly() -> None:
    from fractions import Fraction

    for base in (Fraction(50), Fraction(30), Fraction(1000, 3)):
        for k in (0, 1, 7, 199, 200, 12345):
            sec, ns = tick_time(k, base)
            assert 0 <= ns < 1_000_000_000
            assert tick_of(sec, ns, base) == k
    assert tick_time(-1, Fraction(50)) == (-1, 0) and tick_of(-1, 0, Fraction(50)) == -1


def test_a_real_ros2_octomap_server_is_not_a_lockstep_process() -> None:
    from openral_cfg.transport.node import external_components

    compiled = compile_robot("panda_mobile", ROOT / "robots", LaunchOptions(
        enable_octomap=True, enable_octomap_kernel_check=False, enable_object_detector=True,
        overrides=(Override(component="octomap_server", param="implementation",
                            value="ros2"),)),
        scene_given=False, scenes_dir=ROOT / "scenes", require_scene=True)
    assert compiled.plan is not None
    external = external_components(compiled.plan)
    assert external == {"octomap_server"}
    launched = [n for n, _ in processes(compiled.plan, external)]
    assert "octomap_server" not in launched and "voxel_bridge" in launched
    assert "octomap_server" in [n for n, _ in processes(compiled.plan)]  # openral run's


def test_run_transport_flags_are_checked_before_anything_starts(tmp_path: Path) -> None:
    base = ["run", "--robot", "panda_mobile", "--robots-dir", str(ROOT / "robots"),
            "--scenes-dir", str(ROOT / "scenes")]
    res = runner.invoke(app, [*base, "--domain-id", "7"])
    assert res.exit_code == 2 and "--domain-id" in res.output
    assert not (tmp_path / "bag").exists()


def test_a_dds_run_with_a_bag_it_cannot_write_is_refused_before_any_process_starts(
        tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("an earlier bag\n")
    res = runner.invoke(app, ["run", "--robot", "panda_mobile", "--robots-dir",
                              str(ROOT / "robots"), "--scenes-dir", str(ROOT / "scenes"),
                              "--transport", "dds", "--record", str(bag)])
    assert res.exit_code == 1, res.output
    assert "OR509" in res.output and "already exists" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]  # no partial folder
    assert (bag / "metadata.yaml").read_text() == "an earlier bag\n"
