"""Diagnostics: one result type shared by every stage, the stable code table, reporters.

Codes are stable and never reused: a retired code stays in CODES with ``retired=True``.
Ranges: OR1xx load (YAML), OR2xx schema (pydantic), OR3xx lint (semantics + MJCF),
OR4xx compile, OR5xx run, OR6xx scene files.
"""

from __future__ import annotations

import json
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict

Severity = Literal["error", "warning", "info"]


@dataclass(frozen=True)
class CodeInfo:
    code: str
    name: str
    severity: Severity
    summary: str
    retired: bool = False


_TABLE: tuple[CodeInfo, ...] = (
    # --- load: the file and its YAML -------------------------------------------------
    CodeInfo("OR101", "file-too-large", "error", "file exceeds the 1 MiB limit"),
    CodeInfo("OR102", "invalid-utf8", "error", "file is not valid UTF-8"),
    CodeInfo("OR103", "empty-file", "error", "file is empty or holds only comments"),
    CodeInfo("OR104", "yaml-syntax", "error", "YAML syntax error"),
    CodeInfo(
        "OR105", "top-level-not-mapping", "error", "top level of the document is not a mapping"
    ),
    CodeInfo("OR106", "duplicate-key", "error", "a mapping repeats a key"),
    CodeInfo(
        "OR107", "unsafe-tag", "error", "a YAML tag that is not plain data (never constructed)"
    ),
    CodeInfo("OR108", "alias-limit", "error", "alias expansion exceeds the limit (billion laughs)"),
    CodeInfo(
        "OR109", "yaml11-boolean", "error", "on/off/yes/no read as a boolean where text is expected"
    ),
    CodeInfo("OR110", "file-unreadable", "error", "file does not exist or cannot be read"),
    CodeInfo("OR111", "multiple-documents", "error", "file holds more than one YAML document"),
    CodeInfo("OR112", "nesting-limit", "error", "mappings/lists nested deeper than the limit (64)"),
    # --- schema: pydantic validation mapped to source positions -----------------------
    CodeInfo("OR201", "unknown-key", "error", "key not allowed here"),
    CodeInfo("OR202", "wrong-type", "error", "value has the wrong type"),
    CodeInfo("OR203", "missing-field", "error", "required field is missing"),
    CodeInfo("OR204", "out-of-range", "error", "value outside its allowed range"),
    CodeInfo(
        "OR205", "invalid-ros-name", "error", "name is not a valid ROS name [A-Za-z][A-Za-z0-9_]*"
    ),
    CodeInfo("OR206", "invalid-choice", "error", "value is not one of the allowed choices"),
    CodeInfo("OR207", "invalid-value", "error", "value fails a model constraint"),
    CodeInfo("OR208", "unsupported-schema-version", "error", "schema_version not supported"),
    CodeInfo(
        "OR209", "upstream-version-assumed", "info",
        "no schema_version: read as the upstream OpenRAL format \"0.2\"",
    ),
    CodeInfo(
        "OR210", "upstream-key-dropped", "warning",
        "a key upstream's models lack and silently drop (the default applies there)",
    ),
    CodeInfo(
        "OR211", "upstream-not-convertible", "error",
        "an upstream field with no counterpart the kernel can check (floating/planar joint)",
    ),
    # --- lint: semantics over a valid description and its MJCF ------------------------
    CodeInfo("OR301", "duplicate-sensor", "error", "two sensors share a name"),
    CodeInfo("OR302", "duplicate-joint", "error", "two joints share a name"),
    CodeInfo("OR303", "duplicate-link", "error", "a link is the child of more than one joint"),
    CodeInfo("OR304", "global-frame-camera", "error", "camera frame_id is world/map/odom"),
    CodeInfo(
        "OR305",
        "optical-frame-without-mjcf-camera",
        "error",
        "RGB camera with an *_optical_frame but no metadata.mjcf_camera",
    ),
    CodeInfo(
        "OR306", "mjcf-camera-missing", "error", "metadata.mjcf_camera not a camera in the MJCF"
    ),
    CodeInfo(
        "OR307", "intrinsics-fovy-mismatch", "error", "fy disagrees with the MJCF camera fovy > 1 %"
    ),
    CodeInfo("OR308", "principal-point-outside", "error", "cx/cy outside the image"),
    CodeInfo("OR309", "sim-joint-missing", "error", "sim_joint_name is not a joint in the MJCF"),
    CodeInfo("OR310", "base-body-missing", "error", "sim.base_body is not a body in the MJCF"),
    CodeInfo(
        "OR311", "collision-unknown-link", "error", "collision geometry names an unknown link"
    ),
    CodeInfo(
        "OR312",
        "allowed-pair-unknown-link",
        "error",
        "allowed collision pair names an unknown link",
    ),
    CodeInfo(
        "OR313", "kinematics-mismatch", "error", "robot.yaml kinematics disagree with the MJCF"
    ),
    CodeInfo(
        "OR314", "no-liftable-camera", "warning", "no liftable RGB camera: the detector cannot run"
    ),
    CodeInfo("OR315", "no-depth-sensor", "info", "no depth sensor: OctoMap cannot be enabled"),
    CodeInfo(
        "OR316", "mjcf-unloadable", "error", "the robot's MJCF is missing or does not compile"
    ),
    CodeInfo(
        "OR317", "unknown-frame", "error", "a frame is neither a link nor a declared optical frame"
    ),
    CodeInfo("OR318", "lint-strict-warning", "error", "a warning promoted by --strict"),
    CodeInfo(
        "OR319",
        "home-position-invalid",
        "error",
        "sim.home_joint_positions names no simulated joint, or is outside its limits",
    ),
    CodeInfo(
        "OR320",
        "link-unreachable",
        "error",
        "a joint's parent link is not reachable from base_frame (typo or loop)",
    ),
    CodeInfo(
        "OR330", "camera-pose-aliased", "warning",
        "two sensors render from one MJCF camera under different frame ids",
    ),
    CodeInfo(
        "OR331", "intrinsics-fov-mismatch", "error",
        "intrinsics contradict a field of view declared in the same file by more than 1 %",
    ),
    CodeInfo(
        "OR332", "capability-contradiction", "warning",
        "capabilities contradict the sensors or arms the description declares",
    ),
    CodeInfo(
        "OR333", "base-axis-vertical", "error",
        "a planar base's forward/side joint is left on the default z axis",
    ),
    CodeInfo(
        "OR334", "base-yaw-limited", "warning",
        "a base yaw joint has finite limits though the base rotates freely",
    ),
    CodeInfo(
        "OR335", "gripper-limits-contradict", "error",
        "gripper position_limits contradict the file's own sim.grippers ctrl_range",
    ),
    CodeInfo(
        "OR336", "footprint-radius-too-small", "error",
        "footprint_radius is smaller than the circumscribed radius of footprint_polygon",
    ),
    CodeInfo("OR337", "name-folder-mismatch", "warning", "name differs from the robot's folder"),
    CodeInfo(
        "OR338", "asset-ref-offline", "info",
        "an rd:/menagerie:/gym_aloha:/openarm: reference cannot be resolved offline",
    ),
    CodeInfo(
        "OR339", "asset-file-missing", "error",
        "a file: reference does not name a readable file inside the robot's folder",
    ),
    CodeInfo(
        "OR340", "urdf-mismatch", "error",
        "joints[] disagree with the URDF (names, links, origins, axes, limits or FK)",
    ),
    CodeInfo(
        "OR341", "srdf-mismatch", "warning",
        "allowed_collision_pairs disagree with the SRDF's disable_collisions, or the SRDF "
        "names links the URDF lacks",
    ),
    CodeInfo(
        "OR342", "root-frame-unused", "warning",
        "assets.urdf.root_frame roots no joint: joints[] and the URDF describe two trees",
    ),
    CodeInfo(
        "OR343", "frame-only-in-urdf", "warning",
        "a sensor frame is not in joints[] and the URDF that may hold it cannot be read",
    ),
    CodeInfo(
        "OR344", "urdf-difference-judged", "warning",
        "a limit looser than the URDF's by at most 15 %, or a frame/axis within 1 mm / 0.1°, "
        "beyond print precision: a person must say which file is right",
    ),
    CodeInfo(
        "OR345", "urdf-fixed-joint-folded", "info",
        "joints[] fold a fixed URDF joint into the next joint's origin: the same chain by FK",
    ),
    CodeInfo(
        "OR346", "urdf-name-mapping", "warning",
        "joints[] and the URDF name links/joints apart by one consistent prefix or suffix",
    ),
    # --- compile: flags + description -> plan ----------------------------------------
    CodeInfo(
        "OR401",
        "detector-without-voxel-source",
        "error",
        "--enable-object-detector without --enable-octomap: nothing to lift against",
    ),
    CodeInfo(
        "OR402",
        "detector-without-liftable-camera",
        "error",
        "--enable-object-detector but no liftable RGB camera",
    ),
    CodeInfo("OR403", "octomap-without-depth", "error", "--enable-octomap but no depth sensor"),
    CodeInfo(
        "OR404",
        "kernel-weaker-than-baseline",
        "error",
        "a value would make the safety kernel weaker than its baseline",
    ),
    CodeInfo(
        "OR405",
        "kernel-check-without-capsules",
        "error",
        "--enable-octomap-kernel-check given but the robot declares no collision capsules",
    ),
    CodeInfo(
        "OR406",
        "kernel-voxel-check-unavailable",
        "warning",
        "octomap on, robot has no capsules: the kernel's voxel check cannot run",
    ),
    CodeInfo("OR407", "unknown-override", "error", "--set names an unknown component or parameter"),
    CodeInfo("OR408", "invalid-override", "error", "--set value fails the parameter's model"),
    CodeInfo("OR409", "topic-without-publisher", "error", "a subscribed topic has no publisher"),
    CodeInfo("OR410", "topic-multiple-publishers", "error", "a topic has more than one publisher"),
    CodeInfo(
        "OR411", "invalid-graph-name", "error", "component name or topic is not a valid ROS name"
    ),
    CodeInfo("OR412", "duplicate-component", "error", "two components share a name"),
    CodeInfo(
        "OR413", "robot-not-found", "error", "robot name does not resolve inside --robots-dir"
    ),
    CodeInfo("OR414", "description-invalid", "error", "the robot description has lint errors"),
    CodeInfo(
        "OR415",
        "scene-unavailable",
        "error",
        "scene requested for a robot without an MJCF, or unknown",
    ),
    CodeInfo(
        "OR416",
        "self-collision-checks-nothing",
        "warning",
        "collision geometry on several links, but every pair of them is allowed",
    ),
    CodeInfo(
        "OR417",
        "self-collision-nothing-to-test",
        "warning",
        "collision geometry on fewer than two links: the self-collision check tests no pair",
    ),
    CodeInfo(
        "OR440", "topic-type-conflict", "error", "two ports declare one topic with different types"
    ),
    CodeInfo(
        "OR450", "grab-needs-perception", "error",
        "--grab without the object detector and the voxel map to recall from",
    ),
    CodeInfo(
        "OR451", "grab-needs-arm-and-gripper", "error",
        "--grab on a robot without arm and gripper joints or a planar base (x, y, yaw)",
    ),
    CodeInfo(
        "OR452", "unknown-start-pose", "error", "--start names a pose the scene does not declare"
    ),
    CodeInfo(
        "OR453", "recall-needs-detector", "error",
        "--recall without the object detector: nothing would ever be recalled",
    ),
    CodeInfo(
        "OR454", "label-unknown-to-detector", "error",
        "--grab/--recall LABEL that no label of the scene's objects matches",
    ),
    CodeInfo(
        "OR455", "start-inside-voxel-margin", "warning",
        "a kernel capsule at the start pose is inside the voxel check's reach: E-stop at step 1",
    ),
    CodeInfo(
        "OR456", "pipeline-latency-not-whole-ticks", "error",
        "--pipeline on with a perception latency that is not a whole number (>= 1) of base "
        "ticks",
    ),
    CodeInfo(
        "OR457", "pipeline-latency-past-kernel-deadline", "error",
        "--pipeline on: the perception latency plus the voxel grid's period can exceed the "
        "kernel's world_voxel_deadline_s",
    ),
    # --- render to ROS 2 formats (issue 13) ---------------------------------------------
    CodeInfo(
        "OR460", "ros2-render-refused", "error",
        "the plan has no faithful ROS 2 rendering (a value launch_ros would reject)",
    ),
    CodeInfo(
        "OR462", "ros2-octomap-threshold-differs", "warning",
        "octomap_server.implementation=ros2, whose fixed occupancy threshold 0.5 differs "
        "from the plan's",
    ),
    # --- run ---------------------------------------------------------------------------
    CodeInfo(
        "OR501", "plan-hash-mismatch", "error", "plan file content does not match its plan_hash"
    ),
    CodeInfo(
        "OR502", "plan-posture-below-baseline", "error", "plan kernel posture weaker than baseline"
    ),
    CodeInfo("OR503", "plan-file-invalid", "error", "plan file is not a valid RuntimePlan"),
    CodeInfo("OR504", "component-fault", "error", "a component raised during the run"),
    CodeInfo(
        "OR505", "model-compile-error", "error", "MuJoCo could not compile the composed model"
    ),
    CodeInfo(
        "OR506", "port-undeclared-publish", "error",
        "a component opened a publisher on a topic its plan node does not publish",
    ),
    CodeInfo(
        "OR507", "port-undeclared-subscribe", "error",
        "a component subscribed to a topic its plan node does not subscribe to",
    ),
    CodeInfo(
        "OR508", "plan-topics-mismatch", "error",
        "the plan's topic table differs from the one its components' params give",
    ),
    CodeInfo("OR509", "record-failed", "error", "the rosbag2 recording could not be written"),
    CodeInfo(
        "OR510", "kernel-unverified", "error",
        "the safety kernel was built without the token plan verification produces",
    ),
    CodeInfo("OR511", "live-view-failed", "error",
             "the --foxglove live view could not listen on the address given"),
    CodeInfo(
        "OR520", "plan-without-simulator", "error",
        "`openral run` of a plan that has no simulator (a hardware plan)",
    ),
    CodeInfo("OR525", "out-unwritable", "error",
             "`openral run --out DIR` where DIR is not a folder this run can write"),
    CodeInfo("OR526", "partial-bag-removed", "info",
             "a partial bag a killed run left beside the --record target was removed"),
    # --- where a plan's kernel comes from (openral run PLAN, openral node) -------------
    CodeInfo("OR530", "plan-differs-from-description", "error",
             "the plan differs from the one the compiler derives from its robot description "
             "and options (the first differing field is named)"),
    CodeInfo("OR531", "description-changed", "error",
             "the robot description's content hash is not the one the plan records"),
    CodeInfo("OR532", "description-not-found", "error",
             "the plan's robot description is not found and no signature is required"),
    CodeInfo("OR533", "plan-unsigned", "error",
             "--require-signature given, and the plan carries no signature"),
    CodeInfo("OR534", "plan-signature-invalid", "error",
             "the plan's signature is not a valid ed25519 signature by the required key"),
    CodeInfo("OR535", "key-file-invalid", "error",
             "a key file for signing or verifying cannot be read as an ed25519 key"),
    # --- DDS runs (openral node, openral run --transport dds) -------------------------
    CodeInfo("OR540", "node-kind-absent", "error",
             "`openral node KIND` names a kind the plan has no component of"),
    CodeInfo("OR541", "node-kind-hosted", "error",
             "`openral node KIND` for a kind that runs inside another kind's process"),
    CodeInfo("OR542", "dds-not-matched", "error",
             "a subscription of a DDS run never matched its publisher within the timeout"),
    CodeInfo("OR543", "node-plan-hash", "error",
             "`openral node --plan-hash` differs from the plan file's hash"),
    CodeInfo("OR544", "dds-process-died", "error",
             "a process of a DDS run ended before the run did, or stalled (dropped from "
             "the lockstep)"),
    CodeInfo("OR545", "dds-run-timeout", "error",
             "a DDS run did not finish within its wall-clock budget"),
    CodeInfo("OR546", "dds-no-domain", "error",
             "no free DDS domain id for a run (every automatic one is leased)"),
    CodeInfo("OR547", "dds-foreign-writer", "error",
             "a writer outside the plan wrote on a single-publisher topic of a DDS run"),
    CodeInfo("OR548", "record-incomplete", "warning",
             "the bag of a DDS run holds fewer samples of a topic than the run published"),
    CodeInfo("OR549", "record-type-unknown", "info",
             "`openral record` found a topic whose message type it does not know, and "
             "does not record it"),
    # --- scene files -----------------------------------------------------------------
    CodeInfo(
        "OR601", "scene-object-missing", "error", "scene.yaml names a body not in the scene MJCF"
    ),
    CodeInfo("OR602", "scene-invalid", "error", "scene.yaml fails its model"),
)

CODES: dict[str, CodeInfo] = {c.code: c for c in _TABLE}


class Diagnostic(BaseModel):
    """One finding. Positions are 1-based; 0 means "whole file"."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    code: str
    severity: Severity
    path: str
    line: int = 0
    col: int = 0
    message: str
    hint: str | None = None

    @property
    def is_error(self) -> bool:
        return self.severity == "error"

    def sort_key(self) -> tuple[str, int, int, str]:
        return (self.path, self.line, self.col, self.code)


def diag(
    code: str,
    message: str,
    *,
    path: str,
    line: int = 0,
    col: int = 0,
    hint: str | None = None,
    severity: Severity | None = None,
) -> Diagnostic:
    """Build a Diagnostic whose severity defaults to the code's table entry."""
    info = CODES[code]  # KeyError here is a programming error: every code is in the table
    return Diagnostic(
        code=code,
        severity=severity or info.severity,
        path=path,
        line=line,
        col=col,
        message=message,
        hint=hint,
    )


def has_errors(diagnostics: Iterable[Diagnostic]) -> bool:
    return any(d.is_error for d in diagnostics)


_UNSAFE_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})


def printable(text: str) -> str:
    """Text safe for one terminal line: control, format (e.g. U+202E) and line-separator
    characters are escaped, so a key or path from a hostile file cannot forge a second
    diagnostic line or drive the terminal."""
    if text.isprintable():
        return text
    return "".join(
        c if unicodedata.category(c) not in _UNSAFE_CATEGORIES
        else c.encode("unicode_escape").decode("ascii")
        for c in text
    )


def location(d: Diagnostic) -> str:
    """``path:line:col``, ``path:line``, or ``path`` alone: a position of 0 means none
    (a finding about a whole file, or about a flag named as the path), and printing it as
    ``:0:0`` would point editors at a line that does not exist."""
    where = printable(d.path)
    if d.line > 0:
        where += f":{d.line}" + (f":{d.col}" if d.col > 0 else "")
    return where


def format_text(d: Diagnostic) -> str:
    head = f"{location(d)}: {d.code} {d.severity}: {printable(d.message)}"
    return head if not d.hint else f"{head}\n  hint: {printable(d.hint)}"


def render_text(diagnostics: Sequence[Diagnostic]) -> str:
    return "\n".join(format_text(d) for d in sorted(diagnostics, key=Diagnostic.sort_key))


def render_json(diagnostics: Sequence[Diagnostic], files: int) -> str:
    ordered = sorted(diagnostics, key=Diagnostic.sort_key)
    payload = {"files": files, "diagnostics": [d.model_dump() for d in ordered]}
    return json.dumps(payload, indent=2, sort_keys=True)
