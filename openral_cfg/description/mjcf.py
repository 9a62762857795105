"""Compile a robot's MJCF text with MuJoCo and extract the facts later stages need.

MuJoCo is imported lazily (only a robot with an MJCF pays its ~0.15 s import), and
compiled models are cached by the sha256 of the MJCF text: 200 copies of a robot share
one MJCF and compile it once. The facts (or MuJoCo's reason it does not compile) are
also kept on disk by that hash (facts_cache.py), so an unchanged robot lints and
compiles without importing MuJoCo at all; the model itself is compiled only if a rule
needs it (``CompiledMjcf.model``) and its own answer is not cached either.

MJCF files must be self-contained: ``<include>`` and ``file=`` assets would make MuJoCo
read files outside the load stage (and relative to the working directory, not the
robot's folder), so they are refused with OR316.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from openral_cfg import facts_cache
from openral_cfg.description.loader import SourceDoc
from openral_cfg.description.mjcf_geometry import BodyPose, GeomFact, extract
from openral_cfg.description.mjcf_guard import mjcf_problems
from openral_cfg.description.models import MjcfCamera, MjcfFacts
from openral_cfg.diagnostics import Diagnostic, diag


@dataclass(frozen=True)
class CompiledMjcf:
    """What was read from a model that compiles; ``model``/``data`` are the MuJoCo
    objects (typed Any so this module's importers need not import MuJoCo), compiled on
    first use when the facts came from the disk cache."""

    sha256: str
    cameras: tuple[MjcfCamera, ...]
    joints: tuple[str, ...]
    bodies: tuple[str, ...]
    text: str = field(repr=False, compare=False, default="")
    # Geometry at qpos0 (description/mjcf_geometry.py): what the start-pose clearance
    # check measures against without MuJoCo.
    geoms: tuple[GeomFact, ...] = field(repr=False, compare=False, default=())
    body_poses: dict[str, BodyPose] = field(repr=False, compare=False, default_factory=dict)
    _live: list[Any] = field(default_factory=list, repr=False, compare=False)

    def _model_and_data(self) -> tuple[Any, Any]:
        if not self._live:
            import mujoco

            model = mujoco.MjModel.from_xml_string(self.text)
            self._live.extend((model, mujoco.MjData(model)))
        return self._live[0], self._live[1]

    @property
    def model(self) -> Any:
        return self._model_and_data()[0]

    @property
    def data(self) -> Any:
        return self._model_and_data()[1]


@dataclass(frozen=True)
class MjcfResult:
    facts: MjcfFacts | None
    compiled: CompiledMjcf | None
    diagnostics: tuple[Diagnostic, ...] = ()


_CACHE: dict[str, CompiledMjcf | str] = {}


def compile_mjcf(text: str) -> CompiledMjcf | str:
    """The compiled MJCF, or MuJoCo's (or our) reason it does not compile."""
    key = hashlib.sha256(text.encode("utf-8")).hexdigest()
    cached = _CACHE.get(key)
    if cached is None:
        cached = _compile_uncached(key, text)
        _CACHE[key] = cached
    return cached


def _compile_uncached(key: str, text: str) -> CompiledMjcf | str:
    # The guard runs on every call, cached or not: it is cheap, and it is what keeps
    # MuJoCo from ever seeing a file reference.
    problems = mjcf_problems(text)
    if problems:
        return "; ".join(dict.fromkeys(problems))
    disk_key = facts_cache.key_of("mjcf", text)
    stored = _from_disk(facts_cache.get("mjcf", disk_key), key, text)
    if stored is not None:
        return stored
    found = _compile_with_mujoco(key, text)
    facts_cache.put("mjcf", disk_key, _to_disk(found))
    return found


def _to_disk(found: CompiledMjcf | str) -> dict[str, Any]:
    if isinstance(found, str):
        return {"error": found}
    return {"cameras": [c.model_dump() for c in found.cameras], "joints": list(found.joints),
            "bodies": list(found.bodies), "geoms": [g.model_dump() for g in found.geoms],
            "body_poses": {k: v.model_dump() for k, v in found.body_poses.items()}}


def _from_disk(payload: dict[str, Any] | None, key: str, text: str) -> CompiledMjcf | str | None:
    """A cached entry back as facts; None (rebuild) for anything not of that shape."""
    if payload is None:
        return None
    try:
        if isinstance(payload.get("error"), str):
            return str(payload["error"])
        cameras = tuple(MjcfCamera.model_validate(c) for c in payload["cameras"])
        joints, bodies = payload["joints"], payload["bodies"]
        if not all(isinstance(n, str) for n in (*joints, *bodies)):
            return None
        geoms = tuple(GeomFact.model_validate(g) for g in payload["geoms"])
        poses = {str(k): BodyPose.model_validate(v) for k, v in payload["body_poses"].items()}
        return CompiledMjcf(sha256=key, cameras=cameras, joints=tuple(joints),
                            bodies=tuple(bodies), text=text, geoms=geoms, body_poses=poses)
    except (KeyError, TypeError, ValueError, AttributeError):
        return None


def _compile_with_mujoco(key: str, text: str) -> CompiledMjcf | str:
    import mujoco  # lazy: robots without an MJCF (or with cached facts) never import it

    try:
        model = mujoco.MjModel.from_xml_string(text)
    except Exception as err:  # MuJoCo raises ValueError; anything else is still its message
        return " ".join(str(err).split())
    obj = mujoco.mjtObj

    def names(kind: Any, count: int) -> tuple[str, ...]:
        found = (mujoco.mj_id2name(model, kind, i) for i in range(count))
        return tuple(n for n in found if n)

    cameras = []
    for i in range(model.ncam):
        name = mujoco.mj_id2name(model, obj.mjOBJ_CAMERA, i)
        if name:
            body = mujoco.mj_id2name(model, obj.mjOBJ_BODY, int(model.cam_bodyid[i])) or ""
            cameras.append(MjcfCamera(name=name, fovy_deg=float(model.cam_fovy[i]), body=body))
    geoms, body_poses = extract(mujoco, model)
    return CompiledMjcf(
        sha256=key,
        cameras=tuple(cameras),
        joints=names(obj.mjOBJ_JOINT, model.njnt),
        bodies=names(obj.mjOBJ_BODY, model.nbody),
        text=text,
        geoms=geoms,
        body_poses=body_poses,
        _live=[model, mujoco.MjData(model)],
    )


def mjcf_facts(doc: SourceDoc, robots_dir: Path | None = None) -> MjcfResult:
    """Facts for the doc's MJCF (none when it has no MJCF text)."""
    if doc.mjcf_text is None or doc.mjcf_path is None:
        return MjcfResult(None, None)
    base = robots_dir.resolve() if robots_dir else doc.path.resolve().parent.parent
    rel = _relative(doc.mjcf_path, base)
    compiled = compile_mjcf(doc.mjcf_text)
    if isinstance(compiled, str):
        found = diag(
            "OR316",
            f"MJCF {rel} cannot be used: {compiled}",
            hint="the MJCF must compile on its own (mujoco.MjModel.from_xml_string)",
            **doc.at(("sim", "mjcf")),
        )
        return MjcfResult(None, None, (found,))
    facts = MjcfFacts(
        path=rel, cameras=compiled.cameras, joints=compiled.joints, bodies=compiled.bodies
    )
    return MjcfResult(facts, compiled)


def _relative(path: Path, base: Path) -> str:
    # Plans must not carry absolute paths; a robot outside the robots dir keeps a
    # relative path anyway so the plan stays machine-independent.
    try:
        return path.relative_to(base).as_posix()
    except ValueError:
        return Path(os.path.relpath(path, base)).as_posix()
