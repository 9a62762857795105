"""The graph checks (OR409..OR412) on hand-built nodes."""

from __future__ import annotations

from openral_cfg.compiler.graph import check_graph, make_node
from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.kinds.task_controller import TaskControllerParams


def _node(name: str, pubs: tuple[str, ...], subs: tuple[str, ...]) -> ComponentNode:
    # model_construct: the check must also hold for nodes nobody validated.
    return ComponentNode.model_construct(
        name=name, kind="task_controller", params={}, publishes=pubs, subscribes=subs
    )


def _codes(nodes: list[ComponentNode], external: tuple[str, ...] = ()) -> list[str]:
    return [d.code for d in check_graph(nodes, external, "r/robot.yaml")]


def test_a_connected_graph_passes() -> None:
    nodes = [_node("a", ("/x", "/tf"), ()), _node("b", ("/tf",), ("/x", "/tf"))]
    assert _codes(nodes) == []


def test_dangling_subscription_is_or409() -> None:
    assert _codes([_node("a", (), ("/missing",))]) == ["OR409"]


def test_external_topics_count_as_published() -> None:
    assert _codes([_node("a", (), ("/driver",))], external=("/driver",)) == []


def test_two_publishers_is_or410_except_tf() -> None:
    nodes = [_node("a", ("/x", "/tf"), ()), _node("b", ("/x", "/tf"), ())]
    assert _codes(nodes) == ["OR410"]
    assert _codes([_node("a", ("/x",), ())], external=("/x",)) == ["OR410"]


def test_invalid_names_are_or411() -> None:
    nodes = [_node("bad name", ("/ok",), ()), _node("b", ("/has space",), ("/ok", "x"))]
    codes = _codes(nodes)
    assert codes.count("OR411") == 3 and "OR409" in codes


def test_duplicate_component_names_are_or412() -> None:
    assert _codes([_node("a", (), ()), _node("a", (), ())]) == ["OR412"]


def test_make_node_reads_topics_from_the_params() -> None:
    params = TaskControllerParams(home_joint_positions={}, command_topic="/elsewhere")
    node = make_node("task_controller", params)
    assert node.name == "task_controller"
    assert node.publishes == ("/elsewhere",)
    assert node.subscribes == ("/openral/joint_states",)
