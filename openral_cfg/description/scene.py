"""scenes/<name>.yaml: which MJCF a robot is placed into, where, and which bodies are objects.

The model is frozen and forbids unknown keys like robot.yaml's: a typo such as ``bodi:``
must fail loudly instead of leaving an object unlabelled (the detector would then never
see it). Loading is safe YAML only; every failure is a ``SceneError`` naming the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    ValidationError,
    model_validator,
)

from openral_cfg.description.models import Finite, RosName

MAX_SCENE_BYTES = 256 * 1024

# A plain file name next to the YAML: scenes cannot reach outside scenes/.
MjcfFile = Annotated[
    str, StringConstraints(min_length=1, max_length=256, pattern=r"^[^/\\:]+\.xml$")
]


class Pose2D(BaseModel):
    """Planar pose of the robot root in the scene's world frame."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    xyz: tuple[Finite, Finite, Finite] = Field(
        (0.0, 0.0, 0.0),
        description="Position of the robot's root, metres, in the scene's world frame (z up).")
    yaw_deg: Finite = Field(
        0.0, description="Heading of the robot's root about the world's +z, degrees "
        "(0: facing +x, counter-clockwise positive).")


class SceneObject(BaseModel):
    """A body of the scene MJCF that the detector may label and the grab may lift."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    label: RosName = Field(description=(
        "What the detector calls it, and the LABEL of --recall and --grab; unique."))
    body: RosName = Field(description="The scene MJCF's <body> that is this object; unique.")


class SceneDescription(BaseModel):
    """A scene the sim composes a robot into. ``mjcf`` is a file next to the YAML."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    schema_version: Literal[1] = Field(description="1, the only scene format.")
    name: RosName = Field(description=(
        "Scene name, the NAME of --scene; by convention the file's stem."))
    mjcf: MjcfFile = Field(description=(
        "The scene's MJCF, a file name beside this YAML (no folders); the robot's MJCF is "
        "composed into it."))
    robot_start: Pose2D = Field(Pose2D(), description=(
        "Where the robot's sim.base_body starts, in the scene's world frame."))
    # Per-robot start poses (keyed by robot.yaml name) for robots that need another spot.
    robot_start_overrides: dict[RosName, Pose2D] = Field(default_factory=dict, description=(
        "Start poses by robot name (robot.yaml's name), for robots that need another spot "
        "than robot_start."))
    objects: tuple[SceneObject, ...] = Field((), description=(
        "The scene's objects: the bodies the detector labels."))
    # Named alternatives to robot_start (`openral run --start NAME`), any robot.
    start_poses: dict[RosName, Pose2D] = Field(default_factory=dict, description=(
        "Named alternatives to robot_start for any robot, chosen with --start NAME."))

    @model_validator(mode="after")
    def _unique_objects(self) -> SceneDescription:
        # Labels key the segmentation and the ground truth; bodies key the object map.
        for attr in ("label", "body"):
            seen = [getattr(o, attr) for o in self.objects]
            dupes = sorted({v for v in seen if seen.count(v) > 1})
            if dupes:
                raise ValueError(f"duplicate object {attr}s: {', '.join(dupes)}")
        return self

    def start_for(self, robot: str, start: str | None = None) -> Pose2D:
        if start is not None:
            if start not in self.start_poses:
                from openral_cfg.wording import known_hint

                raise SceneError(f"scene {self.name} has no start pose {start!r} ("
                                 f"{known_hint(start, self.start_poses, 'known')})")
            return self.start_poses[start]
        return self.robot_start_overrides.get(robot, self.robot_start)


class SceneError(ValueError):
    """A scene file that cannot be used; the message starts with the file's path."""


# Pose2D is the compiler's params model (compiler/params.py); its fields are described
# here, for the scene schema only, until that model carries descriptions of its own.
def scene_json_schema() -> dict[str, Any]:
    """JSON Schema of scenes/<name>.yaml, stamped like the other generated schemas."""
    schema = SceneDescription.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "urn:openral-cfg:schema:scene.schema.json"
    schema["title"] = "openral scene"
    return schema


def load_scene(path: Path) -> SceneDescription:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(f"{path}: cannot read scene file ({exc.strerror})") from exc
    if len(raw) > MAX_SCENE_BYTES:
        raise SceneError(f"{path}: scene file is larger than {MAX_SCENE_BYTES} bytes")
    try:
        data = yaml.safe_load(raw.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise SceneError(f"{path}: the top level must be a mapping")
    try:
        return SceneDescription.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or '<root>'}: {err['msg']}"
            for err in exc.errors()
        )
        raise SceneError(f"{path}: {problems}") from exc


def scene_path(scenes_dir: Path, name: str) -> Path:
    return scenes_dir / f"{name}.yaml"
