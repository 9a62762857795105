"""Render a RuntimePlan: launch file, DOT, Mermaid, summary (templates), YAML, JSON.

Reads only the plan. One jinja2 Environment with StrictUndefined (a misspelt variable is
an error, not an empty string) and no autoescape (no target here is HTML): instead every
value a template places goes through the quoting filter of the target language, so a
value can never end its literal, open a new statement or start a new line. Templates hold
loops only; the decisions (what to show, in which order) are made here, in Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from functools import cache
from typing import TYPE_CHECKING, Any, Literal, get_args

if TYPE_CHECKING:
    import jinja2

from openral_cfg.compiler.plan import RuntimePlan, plan_to_json
from openral_cfg.safety.params import BASELINE_CHECKS

Format = Literal["summary", "yaml", "json", "launch", "dot", "mermaid", "urdf", "ros2-params"]
FORMATS: tuple[str, ...] = get_args(Format)
# templates/ ships as the package openral_cfg.bundled.templates (see resources.py).
TEMPLATES_PACKAGE = "openral_cfg.bundled.templates"

# --- quoting filters ----------------------------------------------------------------------


def py_literal(value: Any) -> str:
    """A Python literal for plain data; anything else is refused, not stringified.

    Strings use ascii() so no quote, newline, NUL or bidi control character survives
    unescaped (a "trojan source" label would otherwise render invisibly reordered).
    """
    if value is None or isinstance(value, bool):
        return repr(value)
    if isinstance(value, int):
        return repr(int(value))
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError("a non-finite float has no Python literal")
        return repr(float(value))
    if isinstance(value, str):
        return ascii(str(value))
    if isinstance(value, Mapping):
        items = ", ".join(f"{py_literal(k)}: {py_literal(v)}" for k, v in value.items())
        return "{" + items + "}"
    if isinstance(value, tuple):
        inner = ", ".join(py_literal(v) for v in value)
        return f"({inner},)" if len(value) == 1 else f"({inner})"
    if isinstance(value, list):
        return "[" + ", ".join(py_literal(v) for v in value) + "]"
    raise TypeError(f"no Python literal for {type(value).__name__}")


def one_line(value: Any) -> str:
    """Text for a comment or a terminal: every non-printable character (newline, CR,
    form feed, escape sequences, U+2028...) becomes a space, so it stays on its line."""
    return "".join(c if c.isprintable() else " " for c in str(value))


def dot_quote(value: Any) -> str:
    """A DOT double-quoted string: backslash and quote escaped, line breaks as \\n."""
    text = str(value).replace("\\", "\\\\").replace('"', '\\"')
    text = text.replace("\r\n", "\\n").replace("\n", "\\n").replace("\r", "\\n")
    return '"' + one_line(text) + '"'


_MERMAID_SAFE = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 _./:-")


def mermaid_label(value: Any) -> str:
    """A quoted Mermaid label; every character outside a small safe set becomes a
    `#<code>;` entity, so quotes, brackets, pipes and newlines cannot end the label."""
    return '"' + "".join(c if c in _MERMAID_SAFE else f"#{ord(c)};" for c in str(value)) + '"'


@cache
def environment() -> jinja2.Environment:
    """The one Environment, built on first use: `plan --format json` (the format tools
    and the warm-cache fast path use) never imports jinja2."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader(TEMPLATES_PACKAGE, ""),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters.update(py=py_literal, dot=dot_quote, mermaid=mermaid_label, line=one_line)
    return env



# --- view models (what the templates loop over) ----------------------------------------------


def launch_context(plan: RuntimePlan) -> dict[str, Any]:
    # What runs and with which parameters is decided in ros2.launch; the template loops.
    from openral_cfg.ros2 import launch as ros2_launch

    return {
        "source": f"robots/{plan.robot.description_path}",
        "plan_hash": plan.plan_hash,
        "processes": ros2_launch.openral_processes(plan),
        "nodes": [
            {**vars(n), "remappings": list(n.remappings)} for n in ros2_launch.ros_nodes(plan)
        ],
    }


def graph_context(plan: RuntimePlan) -> dict[str, Any]:
    """Components and topics as numbered nodes: ids are ours (c0, t3), labels are data,
    so no plan value is ever used where the graph language expects an identifier."""
    topics = sorted(
        {
            *plan.external_topics,
            *(t for c in plan.components for t in (*c.publishes, *c.subscribes)),
        }
    )
    tid = {t: f"t{i}" for i, t in enumerate(topics)}
    components = [{"id": f"c{i}", "label": c.name} for i, c in enumerate(plan.components)]
    edges = [(f"c{i}", tid[t]) for i, c in enumerate(plan.components) for t in c.publishes]
    edges += [(tid[t], f"c{i}") for i, c in enumerate(plan.components) for t in c.subscribes]
    edges += [("ext", tid[t]) for t in plan.external_topics]
    return {
        "title": f"{plan.robot.name} plan {plan.plan_hash[:12]}",
        "components": components,
        "externals": [{"id": "ext", "label": "external drivers"}] if plan.external_topics else [],
        "topics": [{"id": tid[t], "label": t} for t in topics],
        "edges": edges,
    }


def posture_lines(plan: RuntimePlan) -> list[str]:
    k = plan.kernel
    extra = [c for c in k.checks if c not in BASELINE_CHECKS]
    base = ", ".join(c for c in k.checks if c in BASELINE_CHECKS)
    compared = "(= baseline)" if not extra else "+ " + ", ".join(extra)
    missing = [c for c in BASELINE_CHECKS if c not in k.checks]
    lines = [f"checks: {base} {compared}"]
    if missing:  # only a hand-built plan can get here; say so loudly
        lines.append("BELOW BASELINE, missing: " + ", ".join(missing))
    voxel = (
        f"on (margin {k.world_voxel_margin_m} m, deadline {k.world_voxel_deadline_s} s, "
        f"at most {k.world_voxel_max_cells} cells)"
        if k.world_voxel_enabled
        else "off"
    )
    lines += [f"world voxel check: {voxel}", f"max joint speed factor: {k.max_joint_speed_factor}"]
    return lines


def _flags(plan: RuntimePlan) -> str:
    o = plan.options

    def flag(name: str, on: bool) -> str:
        return f"--{'' if on else 'no-'}{name}"

    parts = [
        flag("enable-octomap", o.enable_octomap),
        flag("enable-octomap-kernel-check", o.enable_octomap_kernel_check),
        flag("enable-object-detector", o.enable_object_detector),
    ]
    parts += [f"--set {s.component}.{s.param}={s.value}" for s in o.overrides]
    return " ".join(parts)


def summary_context(plan: RuntimePlan) -> dict[str, Any]:
    det = plan.detection_camera
    chosen = (
        [
            f"{det.sensor_id} on {det.image_topic} (frame {det.frame_id}): "
            "the first liftable RGB camera in sensor order"
            + ("" if plan.options.enable_object_detector else "; the detector is off")
        ]
        if det
        else ["none: no liftable RGB camera"]
    )
    others = [c for c in plan.liftable_cameras if det is None or c != det.sensor_id]
    return {
        "robot": plan.robot.name,
        # Format 1 is the default and stays unsaid; another reader is worth a word.
        "source": plan.robot.description_path
        if plan.robot.source_format == "openral-cfg/1"
        else f"{plan.robot.description_path}, read as {plan.robot.source_format}",
        "plan_hash": plan.plan_hash,
        "flags": _flags(plan),
        "scene": plan.scene or "none",
        "chosen": chosen,
        "others": [f"{c}: liftable, used by the lifter, not by the detector" for c in others],
        "rejected": [f"{r.sensor}: {r.reason} ({r.detail})" for r in plan.rejected_cameras],
        "posture": posture_lines(plan),
        "tfs": [f"{t.parent} -> {t.child} (sensor {t.sensor})" for t in plan.tf_broadcasts],
        "warnings": [f"{d.code} {d.message}" for d in plan.diagnostics],
        "components": [
            {
                "name": c.name,
                "publishes": ", ".join(c.publishes) or "-",
                "subscribes": ", ".join(c.subscribes) or "-",
            }
            for c in plan.components
        ],
        "baseline": ", ".join(BASELINE_CHECKS),
        "external": (
            ["external topics (hardware drivers must publish):"]
            + [f"  {t}" for t in plan.external_topics]
            if plan.external_topics
            else []
        ),
    }


# --- dispatch ---------------------------------------------------------------------------------


def _template(
    name: str, context: Callable[[RuntimePlan], dict[str, Any]]
) -> Callable[[RuntimePlan], str]:
    return lambda plan: environment().get_template(name).render(**context(plan))


def _ros2() -> Any:
    # numpy and yaml load with a ROS 2 format, not with every `openral plan`.
    from openral_cfg.ros2 import launch

    return launch


def _yaml(plan: RuntimePlan) -> str:
    import yaml

    exclude = {"signature"} if plan.signature is None else None
    return yaml.safe_dump(plan.model_dump(mode="json", exclude=exclude), sort_keys=True,
                          allow_unicode=False)


RENDERERS: Mapping[str, Callable[[RuntimePlan], str]] = {
    "summary": _template("summary.txt.j2", summary_context),
    "yaml": _yaml,
    "json": plan_to_json,
    "launch": _template("launch.py.j2", launch_context),
    "dot": _template("plan.dot.j2", graph_context),
    "mermaid": _template("plan.mmd.j2", graph_context),
    # ROS 2 formats (issue 13): a failure is a ros2.urdf.Ros2RenderError with a code.
    "urdf": lambda plan: _ros2().render_urdf(plan),
    "ros2-params": lambda plan: _ros2().render_params_file(plan),
}


def render(plan: RuntimePlan, fmt: str) -> str:
    """The plan in format ``fmt`` (one of FORMATS); KeyError for anything else."""
    return RENDERERS[fmt](plan)
