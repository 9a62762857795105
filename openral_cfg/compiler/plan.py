"""RuntimePlan: the reviewable, hashed artifact between compile and render/run.

Render and run read only this. Serialisation is canonical (sorted keys, no timestamps,
no absolute paths) so two compiles of the same input are byte-identical and a hand edit
is caught by `plan_hash`.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, model_validator

from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.contracts.params import Params
from openral_cfg.description.models import RosName, SourceFormat
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.kinds import PARAMS_BY_KIND, KindName
from openral_cfg.kinds.cameras import DetectionCamera, RejectedCamera, TfBroadcast
from openral_cfg.safety.params import KernelPosture

PLAN_VERSION = 1
RobotsDirOrigin = Literal["given", "working_dir", "bundled"]
P = TypeVar("P", bound=Params)


class Artifact(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RobotRef(Artifact):
    name: RosName
    description_path: str  # relative to the robots dir, e.g. "panda_mobile/robot.yaml"
    # Which robots dir that was, as a word (a plan holds no absolute path): --robots-dir
    # or a PATH argument ("given"), ./robots ("working_dir"), the package's examples.
    robots_dir_origin: RobotsDirOrigin = "working_dir"
    embodiment_kind: str
    base_frame: RosName
    odom_frame: RosName
    map_frame: RosName
    # Which reader the description came through; recorded, never branched on.
    source_format: SourceFormat = "openral-cfg/1"
    # sha256 of robot.yaml and the MJCF, URDF and SRDF it reads (description/digest.py).
    # The runtime recomputes it from the files it finds and refuses a mismatch (OR512);
    # "" (a plan of an older openral) is refused the same way.
    description_hash: str = ""


QosProfile = Literal["reliable", "sensor_data", "transient_local"]


class TopicDecl(Artifact):
    """One topic of the graph: its ROS 2 message type and the QoS its publisher offers
    (sensor streams best effort, /tf_static transient local depth 1, the rest reliable)."""

    name: str
    msg_type: str
    qos: QosProfile


class ComponentNode(Artifact):
    name: RosName
    kind: KindName
    params: dict[str, Any]
    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]

    @model_validator(mode="after")
    def _params_fit_kind(self) -> ComponentNode:
        PARAMS_BY_KIND[self.kind].model_validate(self.params)
        return self

    def typed(self, model: type[P]) -> P:
        if PARAMS_BY_KIND[self.kind] is not model:
            raise TypeError(f"component {self.name} is a {self.kind}, not {model.__name__}")
        return model.model_validate(self.params)


class PipelinePlan(Artifact):
    """``--pipeline on`` resolved (compiler/pipeline.py): the perception stage's
    components (contiguous in plan order) run in a worker on the inputs of tick k, and
    what they publish is delivered on the run's bus at tick k + latency_ticks, at the
    stage's place in plan order. Stamps stay the sensors' stamps."""

    components: tuple[RosName, ...]
    latency_s: float
    latency_ticks: int  # latency_s x base_hz, a whole number >= 1 (OR456)
    base_hz: float
    # The kernel's worst grid age with this latency, when its voxel check is on (None
    # otherwise): latency + the grid's own period and lag, <= its deadline (OR457).
    kernel_grid_age_max_s: float | None = None
    # The depth cameras the worker renders itself (runtime/remote_render.py): the sensor
    # bridge's depth cameras whose depth and points topics only stage components read,
    # so the main loop ships the kinematic state instead of rendering. A run whose
    # recorder or live view reads the bridge's topics renders them on the main loop all
    # the same (runner/inprocess.py, worker_cameras).
    worker_cameras: tuple[RosName, ...] = ()


class PlanSignature(Artifact):
    """An ed25519 signature over the canonical JSON of the plan without this field
    (compiler/signing.py). Outside the plan hash too: signing leaves ``plan_hash`` (and
    the launch file's ``--plan-hash``) unchanged."""

    algorithm: Literal["ed25519"] = "ed25519"
    key_id: str  # sha256 of the raw 32-byte public key, hex: which key signed
    value: str  # the 64-byte signature, base64


class RuntimePlan(Artifact):
    plan_version: Literal[1] = PLAN_VERSION
    robot: RobotRef
    options: LaunchOptions
    scene: RosName | None
    detection_camera: DetectionCamera | None
    rejected_cameras: tuple[RejectedCamera, ...]
    # Every liftable RGB camera in sensor order (the first is the detection camera); the
    # lifter may use all of them, only the detector is pinned to one.
    liftable_cameras: tuple[RosName, ...] = ()
    tf_broadcasts: tuple[TfBroadcast, ...]
    kernel: KernelPosture
    components: tuple[ComponentNode, ...]
    # Topics published outside the plan (hardware drivers) for robots without a sim.
    external_topics: tuple[str, ...] = ()
    # Every topic of the graph with its message type, sorted by name.
    topics: tuple[TopicDecl, ...] = ()
    diagnostics: tuple[Diagnostic, ...] = ()
    # Present iff --pipeline on and the plan has perception components to pipeline.
    pipeline: PipelinePlan | None = None
    plan_hash: str = ""
    # Present only in a plan written by `openral plan --sign KEYFILE`.
    signature: PlanSignature | None = None

    def component(self, kind: str) -> ComponentNode | None:
        return next((c for c in self.components if c.kind == kind), None)

    def component_named(self, name: str) -> ComponentNode | None:
        return next((c for c in self.components if c.name == name), None)

    def topic(self, name: str) -> TopicDecl | None:
        return next((t for t in self.topics if t.name == name), None)


def canonical_json(data: Any) -> str:
    return json.dumps(data, sort_keys=True, indent=2, ensure_ascii=False) + "\n"


def content_hash(plan: RuntimePlan) -> str:
    """sha256 over the canonical JSON of everything but plan_hash and the signature."""
    body = plan.model_dump(mode="json", exclude={"plan_hash", "signature"})
    return hashlib.sha256(canonical_json(body).encode("utf-8")).hexdigest()


def signed_bytes(plan: RuntimePlan) -> bytes:
    """What a signature covers: the canonical JSON of the whole plan but the signature
    (so the plan_hash is signed with the content it seals)."""
    return canonical_json(plan.model_dump(mode="json", exclude={"signature"})).encode("utf-8")


def seal(plan: RuntimePlan) -> RuntimePlan:
    return plan.model_copy(update={"plan_hash": content_hash(plan)})


def plan_to_json(plan: RuntimePlan) -> str:
    # An unsigned plan has no signature key at all: its file is the one it always was.
    exclude = {"signature"} if plan.signature is None else None
    return canonical_json(plan.model_dump(mode="json", exclude=exclude))
