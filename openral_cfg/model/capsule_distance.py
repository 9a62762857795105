"""Signed clearance between capsules and MuJoCo primitives (plane, sphere, capsule,
cylinder, box), vectorised over every capsule x geom pair.

Each primitive's signed distance function (SDF: the distance to its surface, negative
inside) is convex, and so is its restriction to a capsule's segment p(t), t in [0, 1].
The least SDF over the segment is found by golden-section search (exact for a convex
function up to the bracket, which 80 steps shrink below 1e-16), all pairs at once, and
the capsule's radius is subtracted: the clearance from the capsule's surface to the
primitive's, negative when they overlap (for a deep overlap the value is the SDF's, not
MuJoCo's penetration depth, but it is negative either way). tests/unit/test_start_clearance.py
compares the numbers with MuJoCo's mj_geomDistance.

A MuJoCo plane is the half-space below its z = 0 (it is infinite whatever its size).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from openral_cfg.description.mjcf_geometry import GeomFact

_STEPS = 80
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def _sdf(kind: str, p: np.ndarray, size: np.ndarray) -> np.ndarray:
    """SDF of one primitive kind at local points ``p`` (..., 3); ``size`` (..., 3)."""
    if kind == "plane":
        return p[..., 2]
    if kind == "sphere":
        return np.linalg.norm(p, axis=-1) - size[..., 0]
    if kind == "capsule":
        z = np.clip(p[..., 2], -size[..., 1], size[..., 1])
        return np.sqrt(p[..., 0] ** 2 + p[..., 1] ** 2 + (p[..., 2] - z) ** 2) - size[..., 0]
    if kind == "cylinder":
        qr = np.hypot(p[..., 0], p[..., 1]) - size[..., 0]
        qz = np.abs(p[..., 2]) - size[..., 1]
        outside = np.hypot(np.maximum(qr, 0.0), np.maximum(qz, 0.0))
        return outside + np.minimum(np.maximum(qr, qz), 0.0)
    if kind == "box":
        q = np.abs(p) - size
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        return outside + np.minimum(q.max(axis=-1), 0.0)
    raise ValueError(f"no distance for primitive {kind!r}")


def capsule_clearances(start: np.ndarray, end: np.ndarray, radius: np.ndarray,
                       geoms: Sequence[GeomFact]) -> np.ndarray:
    """(G, N) clearances of G capsules (segments ``start``/``end`` (G, 3) in the geoms'
    world frame, ``radius`` (G,)) to N geoms; +inf where N is 0."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    out = np.full((len(start), len(geoms)), np.inf)
    kinds = sorted({g.kind for g in geoms})
    for kind in kinds:
        idx = np.array([i for i, g in enumerate(geoms) if g.kind == kind], dtype=np.intp)
        rot = np.array([g.mat for g in (geoms[i] for i in idx)], float).reshape(-1, 3, 3)
        pos = np.array([geoms[i].pos for i in idx], float)
        size = np.array([geoms[i].size for i in idx], float)
        # Segment ends in each geom's frame: (G, n, 3), local = R^T (x - pos).
        a = np.einsum("nji,gnj->gni", rot, start[:, None, :] - pos[None])
        b = np.einsum("nji,gnj->gni", rot, end[:, None, :] - pos[None])
        out[:, idx] = _least_sdf(kind, a, b, size[None]) - radius[:, None]
    return out


def _least_sdf(kind: str, a: np.ndarray, b: np.ndarray, size: np.ndarray) -> np.ndarray:
    """min over t in [0, 1] of sdf(a + t (b - a)), per pair, by golden-section search."""
    d = b - a

    def f(t: np.ndarray) -> np.ndarray:
        return _sdf(kind, a + t[..., None] * d, size)

    lo = np.zeros(a.shape[:-1])
    hi = np.ones(a.shape[:-1])
    c = hi - _INV_PHI * (hi - lo)
    e = lo + _INV_PHI * (hi - lo)
    fc, fe = f(c), f(e)
    for _ in range(_STEPS):
        left = fc <= fe  # the minimum lies in [lo, e]
        hi = np.where(left, e, hi)
        lo = np.where(left, lo, c)
        c_new = hi - _INV_PHI * (hi - lo)
        e_new = lo + _INV_PHI * (hi - lo)
        # One of the two interior points carries over; evaluate both (simpler, cheap).
        c, e = c_new, e_new
        fc, fe = f(c), f(e)
    best = np.minimum(np.minimum(fc, fe), np.minimum(f(np.zeros_like(lo)), f(np.ones_like(lo))))
    return best
