"""A kind declares itself: a kind defined only in the test tree (tests/fixtures/
heartbeat_kind.py) is registered with one call and then compiles into a plan, takes
`--set`, validates as a plan node, and runs in-process, with no product file touched."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from fixtures import heartbeat_kind as hb
from pydantic import ValidationError
from typer.testing import CliRunner

from openral_cfg import kinds
from openral_cfg.cli import app
from openral_cfg.commands.schema import plan_schema
from openral_cfg.compiler.compile import present_kinds
from openral_cfg.compiler.overrides import overridable_fields, parse_set_flag
from openral_cfg.compiler.plan import ComponentNode, RuntimePlan, plan_to_json
from openral_cfg.compose import Compiled, compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds import safety_kernel
from openral_cfg.runtime.component import REGISTRY, load_registry
from openral_cfg.safety.verification import PlanVerification
from openral_cfg.trust import verify_for_run

ROOT = Path(__file__).resolve().parents[2]
ROBOTS_DIR = ROOT / "robots"
SCENES_DIR = ROOT / "scenes"
KERNEL = safety_kernel.KIND.name


@pytest.fixture
def heartbeat(monkeypatch: pytest.MonkeyPatch) -> Iterator[kinds.KindSpec]:
    """The heartbeat kind registered (just before the kernel, which runs last) and
    present; the registry is the product's again afterwards."""
    monkeypatch.setattr(hb, "ENABLED", True)
    with kinds.register(hb.KIND, before=KERNEL) as spec:
        yield spec
    assert hb.NAME not in kinds.BY_NAME


def compiled(*sets: str, **options: object) -> Compiled:
    overrides = tuple(parse_set_flag(s) for s in sets)  # what `openral plan --set` parses
    return compile_robot("panda_mobile", ROBOTS_DIR, LaunchOptions(overrides=overrides,
                                                                   **options))  # type: ignore[arg-type]


def plan_of(*sets: str, **options: object) -> RuntimePlan:
    result = compiled(*sets, **options)
    assert result.plan is not None, result.diagnostics
    return result.plan


def errors(result: Compiled) -> list[tuple[str, str, str | None]]:
    return [(d.code, d.message, d.hint) for d in result.diagnostics if d.is_error]


def test_the_registry_is_the_products_kinds_without_a_registration() -> None:
    assert kinds.KIND_NAMES == kinds.PRODUCT_KIND_NAMES
    assert hb.NAME not in kinds.PARAMS_BY_KIND


def test_registered_kind_compiles_into_the_plan_with_set(heartbeat: kinds.KindSpec) -> None:
    plan = plan_of("heartbeat.rate_hz=10")
    names = [c.kind for c in plan.components]
    # In plan (start/step) order: registered before the kernel, which filters last.
    assert names == ["mujoco_sim", "sim_sensor_bridge", "task_controller", hb.NAME, KERNEL]
    node = plan.component(hb.NAME)
    assert node is not None
    assert node.params == {"rate_hz": 10.0, "base_frame": "base_link",
                           "heartbeat_topic": hb.TOPIC}
    assert (node.publishes, node.subscribes) == ((hb.TOPIC,), ())
    decl = plan.topic(hb.TOPIC)
    assert decl is not None and (decl.msg_type, decl.qos) == (hb.MSG_TYPE, "reliable")
    # The plan is a valid plan: it re-validates from its JSON and passes the runner's
    # verification (wiring re-derived from each node's typed params).
    again = RuntimePlan.model_validate_json(plan_to_json(plan))
    assert again == plan
    assert isinstance(verify_for_run(again, ROBOTS_DIR), PlanVerification)


def test_default_rate_without_set(heartbeat: kinds.KindSpec) -> None:
    node = plan_of().component(hb.NAME)
    assert node is not None and node.params["rate_hz"] == 2.0


def test_presence_rule_decides_what_set_may_name(heartbeat: kinds.KindSpec,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    result = compiled()
    assert result.plan is not None
    assert hb.NAME in present_kinds(*_inputs())
    monkeypatch.setattr(hb, "ENABLED", False)
    assert hb.NAME not in present_kinds(*_inputs())
    off = compiled("heartbeat.rate_hz=10")
    assert errors(off) == [("OR407", "--set heartbeat.rate_hz: heartbeat is not part of "
                            "this plan", "heartbeat is added by the heartbeat test flag")]


def test_registered_but_absent_the_plan_is_byte_identical() -> None:
    product = plan_to_json(plan_of())
    with kinds.register(hb.KIND, before=KERNEL):  # hb.ENABLED is off
        assert plan_to_json(plan_of()) == product


def _inputs() -> tuple[object, LaunchOptions]:
    from openral_cfg.lint.pipeline import lint_file

    lint = lint_file(ROBOTS_DIR / "panda_mobile" / "robot.yaml", ROBOTS_DIR)
    assert lint.description is not None
    return lint.description, LaunchOptions()


def test_set_values_are_checked_against_the_kinds_params(heartbeat: kinds.KindSpec) -> None:
    assert overridable_fields(hb.NAME) == ("rate_hz",)  # the topic and frame are wiring
    bad = compiled("heartbeat.rate_hz=fast", "heartbeat.heartbeat_topic=/elsewhere",
                   "heartbeat.rate=3")
    found = errors(bad)
    assert [c for c, _, _ in found] == ["OR407", "OR407", "OR408"]
    assert ("OR408", "--set heartbeat.rate_hz=fast: Input should be a valid number, unable "
            "to parse string as a number", "give a value of type float (> 0, <= 1000)"
            ) in found
    assert any(m == "--set heartbeat.heartbeat_topic: heartbeat_topic of heartbeat is set by "
               "the compiler (from robot.yaml and the plan's wiring), not by --set"
               for _, m, _ in found)
    assert any(h is not None and h.startswith("did you mean 'rate_hz'?") for _, _, h in found)


def test_an_unregistered_kind_is_refused_everywhere() -> None:
    result = compiled("heartbeat.rate_hz=10")
    assert [(c, m) for c, m, _ in errors(result)] == [
        ("OR407", "--set heartbeat.rate_hz: no component kind 'heartbeat'")]
    with pytest.raises(ValidationError) as info:
        ComponentNode(name="hb", kind=hb.NAME, params={}, publishes=(), subscribes=())
    assert info.value.errors()[0]["type"] == "literal_error"


def test_registering_keeps_the_committed_plan_schema(heartbeat: kinds.KindSpec) -> None:
    committed = json.loads((ROOT / "schemas" / "plan.schema.json").read_text())
    built = plan_schema()
    assert built["$defs"]["ComponentNode"] == committed["$defs"]["ComponentNode"]
    assert built["$defs"]["ComponentNode"]["properties"]["kind"]["enum"] == list(
        kinds.PRODUCT_KIND_NAMES)


def test_register_refuses_a_second_kind_of_the_same_name(heartbeat: kinds.KindSpec) -> None:
    with pytest.raises(ValueError, match="already registered"):
        kinds.register(hb.KIND)
    with pytest.raises(ValueError, match="params HeartbeatParams already belong to a kind"):
        kinds.register(replace(hb.KIND, name="other"))

    class OtherParams(hb.HeartbeatParams):
        pass

    with pytest.raises(ValueError, match="no component kind 'nowhere' to register 'other'"):
        kinds.register(replace(hb.KIND, name="other", params=OtherParams), before="nowhere")
    assert "other" not in kinds.BY_NAME


def test_the_runtime_registry_follows_the_kind_registry(heartbeat: kinds.KindSpec) -> None:
    load_registry()
    assert REGISTRY[hb.NAME] is hb.Heartbeat
    assert hb.Heartbeat.kind == hb.NAME


def test_the_runtime_registry_drops_an_undone_kind() -> None:
    with kinds.register(hb.KIND):
        load_registry()
        assert REGISTRY[hb.NAME] is hb.Heartbeat
    load_registry()
    assert hb.NAME not in REGISTRY


def test_openral_plan_takes_set_on_a_registered_kind(heartbeat: kinds.KindSpec) -> None:
    result = CliRunner().invoke(app, ["plan", "--robot", "panda_mobile", "--robots-dir",
                                      str(ROBOTS_DIR), "--set", "heartbeat.rate_hz=10",
                                      "--format", "json"])
    assert result.exit_code == 0, result.stderr
    node = next(c for c in json.loads(result.stdout)["components"] if c["kind"] == hb.NAME)
    assert node["params"]["rate_hz"] == 10.0


@pytest.mark.sim
def test_registered_kind_runs_in_process(heartbeat: kinds.KindSpec,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """Run the plan for 1 s of sim time: the heartbeat steps at 10 Hz (its --set rate, not
    its default 2 Hz), and a subscriber on the run's bus receives every counter."""
    monkeypatch.setenv("MUJOCO_GL", "egl")
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    plan = plan_of("heartbeat.rate_hz=10")
    monkeypatch.setattr(hb.Heartbeat, "built", [])
    received: list[object] = []
    subscription: list[object] = []

    def on_tick(t: float) -> None:
        if not subscription:  # the first tick: components exist, the bus is theirs
            (component,) = hb.Heartbeat.built
            subscription.append(component.ctx.bus.subscribe(hb.TOPIC, "test"))
        received.extend(subscription[0].drain())  # type: ignore[attr-defined]

    outcome = run_plan(plan, RunSettings(robots_dir=ROBOTS_DIR, scenes_dir=SCENES_DIR,
                                         duration_s=1.0), on_tick=on_tick)
    assert outcome.report is not None, outcome.diagnostics
    assert outcome.report.completed and outcome.report.fault is None
    (component,) = hb.Heartbeat.built
    published = outcome.report.topics[hb.TOPIC]
    assert published == component.count
    assert 10 <= published <= 11  # 10 Hz over 1 s of sim time (2 Hz would give 2 or 3)
    counts = hb.counters(received)
    # Subscribed after the first tick's step: every later counter arrives, in order.
    assert counts == list(range(published - len(counts), published))
    assert len(counts) >= published - 1
    assert all(m.detail == hb.NAME for m in received)  # type: ignore[attr-defined]
