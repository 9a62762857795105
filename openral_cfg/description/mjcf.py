"""Compile a robot's MJCF text with MuJoCo and extract the facts later stages need.

MuJoCo is imported lazily (only a robot with an MJCF pays its ~0.15 s import), and
compiled models are cached by the sha256 of the MJCF text: 200 copies of a robot share
one MJCF and compile it once. MJCF files must be self-contained: ``<include>`` and
``file=`` assets would make MuJoCo read files outside the load stage (and relative to
the working directory, not the robot's folder), so they are refused with OR316.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from openral_cfg.description.loader import SourceDoc
from openral_cfg.description.mjcf_guard import mjcf_problems
from openral_cfg.description.models import MjcfCamera, MjcfFacts
from openral_cfg.diagnostics import Diagnostic, diag


@dataclass(frozen=True)
class CompiledMjcf:
    """A compiled model and what was read from it. ``model``/``data`` are MuJoCo
    objects (typed Any so this module's importers need not import MuJoCo)."""

    sha256: str
    model: Any
    data: Any
    cameras: tuple[MjcfCamera, ...]
    joints: tuple[str, ...]
    bodies: tuple[str, ...]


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
    problems = mjcf_problems(text)
    if problems:
        return "; ".join(dict.fromkeys(problems))
    import mujoco  # lazy: robots without an MJCF never import it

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
    return CompiledMjcf(
        sha256=key,
        model=model,
        data=mujoco.MjData(model),
        cameras=tuple(cameras),
        joints=names(obj.mjOBJ_JOINT, model.njnt),
        bodies=names(obj.mjOBJ_BODY, model.nbody),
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
