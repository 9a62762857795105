"""Geometry facts of a compiled MJCF: its geoms as primitives and its body poses at qpos0.

Extracted with MuJoCo once per MJCF text and kept in the facts cache beside the cameras
and names (description/mjcf.py), so a warm `plan` can measure clearances with numpy and
never import MuJoCo. Poses are in the model's own world frame at ``qpos0`` (what MjData
starts from): for a scene that is the kitchen frame, for a robot MJCF the frame the
scene's start pose places.

Primitives are what the capsule distances (openral_cfg/capsule_distance.py) handle:
plane, sphere, capsule, cylinder, box. A geom of any other type (ellipsoid, mesh, height
field, SDF) becomes the box of its axis-aligned bounding box in the geom frame
(``approx``): it encloses the shape, so a clearance to it is never larger than the true
one.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

PrimitiveKind = Literal["plane", "sphere", "capsule", "cylinder", "box"]
# mujoco.mjtGeom values (stable since MuJoCo 2.x); avoids importing MuJoCo to read facts.
_KIND_OF_TYPE: dict[int, PrimitiveKind] = {0: "plane", 2: "sphere", 3: "capsule",
                                           5: "cylinder", 6: "box"}
Vec3 = tuple[float, float, float]
Mat3 = tuple[float, float, float, float, float, float, float, float, float]


class GeomFact(BaseModel):
    """One geom at qpos0: MuJoCo's ``size`` convention (half sizes; a capsule's and a
    cylinder's size[1] is the half length along the geom's z) and world pose."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str  # "" when the MJCF leaves the geom unnamed
    body: str  # the body that owns it ("world" for the worldbody)
    kind: PrimitiveKind
    size: Vec3
    pos: Vec3
    mat: Mat3  # row-major rotation world_from_geom
    group: int  # MuJoCo's visual group (0..5); the renderer shows 0, 1 and 2 by default
    approx: bool = False  # a bounding box stands in for the shape

    @property
    def shown(self) -> str:
        return self.name or f"a geom of {self.body}"


class BodyPose(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    pos: Vec3
    mat: Mat3


def extract(mujoco: Any, model: Any) -> tuple[tuple[GeomFact, ...], dict[str, BodyPose]]:
    """Every geom and every named body of ``model`` at qpos0 (forward kinematics only)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    obj = mujoco.mjtObj

    def vec(values: Any) -> Vec3:
        return (float(values[0]), float(values[1]), float(values[2]))

    def mat(values: Any) -> Mat3:
        return tuple(float(v) for v in values)  # type: ignore[return-value]

    geoms = []
    for i in range(model.ngeom):
        body_id = int(model.geom_bodyid[i])
        body = mujoco.mj_id2name(model, obj.mjOBJ_BODY, body_id) or f"body{body_id}"
        kind = _KIND_OF_TYPE.get(int(model.geom_type[i]))
        rot = data.geom_xmat[i].reshape(3, 3)
        pos, size = data.geom_xpos[i], model.geom_size[i]
        if kind is None:  # the geom-frame AABB (centre, half sizes) as a box
            centre, half = model.geom_aabb[i][:3], model.geom_aabb[i][3:]
            pos, size, kind = pos + rot @ centre, half, "box"
        geoms.append(GeomFact(
            name=mujoco.mj_id2name(model, obj.mjOBJ_GEOM, i) or "", body=body, kind=kind,
            size=vec(size), pos=vec(pos), mat=mat(data.geom_xmat[i]),
            group=int(model.geom_group[i]),
            approx=int(model.geom_type[i]) not in _KIND_OF_TYPE))
    bodies = {}
    for b in range(model.nbody):
        name = mujoco.mj_id2name(model, obj.mjOBJ_BODY, b)
        if name:
            bodies[name] = BodyPose(pos=vec(data.xpos[b]), mat=mat(data.xmat[b]))
    return tuple(geoms), bodies
