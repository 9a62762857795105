"""Forward kinematics from robot.yaml ``JointSpec``s, batched over configurations.

``KinematicTree(joints, root)`` expresses every link reachable from ``root`` in the
``root`` frame. The joint graph is walked in both directions, so the root need not be
the tree's topological root: with ``root="base_link"`` a planar base chain
(``odom -> base_x -> base_y -> base_link``, joints with role ``base``) is walked
backwards and simply yields ``odom`` expressed in ``base_link``. The safety kernel
expresses capsules in ``base_link``, so base joint values only move frames above
``base_link`` and never change a capsule pose; they may be omitted (they read as 0).

Configurations are ``(B, n)`` arrays in ``movable_names`` order; poses come back as
``(B, L, 4, 4)`` arrays of ``T_root_from_link`` in ``link_names`` order.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from openral_cfg.description.models import CollisionGeometry, JointSpec
from openral_cfg.geometry import make_transform, rpy_to_matrix


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class _Edge:
    """One step of the walk from the root: ``joint`` index, the link it reaches, the link
    it starts from, and whether the joint is traversed child -> parent."""

    joint: int
    to_link: int
    from_link: int
    reverse: bool


class KinematicTree:
    def __init__(self, joints: Sequence[JointSpec], root: str) -> None:
        self.joints = tuple(joints)
        self.root = root
        self.movable_names: tuple[str, ...] = tuple(j.name for j in self.joints if j.movable)
        self._movable_col = {name: i for i, name in enumerate(self.movable_names)}
        n_j = len(self.joints)
        # Per-joint constants, so a batch of motions is built with a handful of array ops.
        self._origin = np.stack(
            [make_transform(rpy_to_matrix(j.origin_rpy), j.origin_xyz) for j in self.joints]
        ) if n_j else np.zeros((0, 4, 4))
        axes = np.array([j.axis_xyz for j in self.joints], dtype=float).reshape(n_j, 3)
        axes /= np.maximum(np.linalg.norm(axes, axis=1, keepdims=True), 1e-300)
        self._axis = axes
        self._k = np.stack([_skew(a) for a in axes]) if n_j else np.zeros((0, 3, 3))
        self._k2 = self._k @ self._k
        rot = [j.joint_type in ("revolute", "continuous") for j in self.joints]
        self._rotary = np.array(rot, dtype=float)
        self._prismatic = np.array([j.joint_type == "prismatic" for j in self.joints], float)
        # Column of q feeding each joint (fixed joints read a dummy zero column at the end).
        self._col = np.array(
            [self._movable_col.get(j.name, len(self.movable_names)) for j in self.joints],
            dtype=np.intp,
        )
        self.link_names, self._edges = self._walk()
        self.link_index = {name: i for i, name in enumerate(self.link_names)}

    def _walk(self) -> tuple[tuple[str, ...], tuple[_Edge, ...]]:
        adjacent: dict[str, list[tuple[int, str, bool]]] = {}
        for idx, j in enumerate(self.joints):
            adjacent.setdefault(j.parent_link, []).append((idx, j.child_link, False))
            adjacent.setdefault(j.child_link, []).append((idx, j.parent_link, True))
        names = [self.root]
        index = {self.root: 0}
        edges: list[_Edge] = []
        queue = deque([self.root])
        while queue:
            link = queue.popleft()
            for idx, other, reverse in adjacent.get(link, ()):
                if other in index:
                    continue
                index[other] = len(names)
                names.append(other)
                edges.append(_Edge(idx, index[other], index[link], reverse))
                queue.append(other)
        return tuple(names), tuple(edges)

    def edges_to(self, links: Sequence[str]) -> tuple[_Edge, ...]:
        """The walk restricted to the paths from the root to ``links`` (in walk order), for
        callers that need a few links every tick (the kernel needs only capsule links)."""
        reaches = {e.to_link: e for e in self._edges}
        needed: set[int] = set()
        for name in links:
            i = self.link_index[name]
            while i in reaches and i not in needed:
                needed.add(i)
                i = reaches[i].from_link
        return tuple(e for e in self._edges if e.to_link in needed)

    def column(self, name: str) -> int | None:
        return self._movable_col.get(name)

    def joint_constants(self, joints: np.ndarray) -> tuple[np.ndarray, ...]:
        """What ``joint_transforms`` builds joints ``joints`` from, for code that walks a
        chain itself (the compiled IK): origin (J, 4, 4), the column of q (J,; -1 for a
        joint with none), rotary and prismatic flags (J,), unit axis (J, 3), and its skew
        matrix and square (J, 3, 3). Copies, contiguous."""
        col = self._col[joints].copy()
        col[col == len(self.movable_names)] = -1
        return tuple(np.ascontiguousarray(a) for a in (
            self._origin[joints], col, self._rotary[joints], self._prismatic[joints],
            self._axis[joints], self._k[joints], self._k2[joints]))

    def joint_transforms(self, q: np.ndarray, joints: np.ndarray | None = None) -> np.ndarray:
        """(B, J, 4, 4) ``T_parent_from_child`` of every joint at configurations ``q``; with
        ``joints`` (indices into ``self.joints``), of those joints only, in that order."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        b = q.shape[0]
        sel = slice(None) if joints is None else joints
        padded = np.concatenate([q, np.zeros((b, 1))], axis=1)
        theta = padded[:, self._col[sel]]  # (B, J)
        rotary, prismatic = self._rotary[sel], self._prismatic[sel]
        s = (np.sin(theta) * rotary)[..., None, None]
        c1 = ((1.0 - np.cos(theta)) * rotary)[..., None, None]
        motion = np.zeros((b, theta.shape[1], 4, 4))
        # Rodrigues, all joints at once; non-rotary joints get s = c1 = 0, i.e. identity.
        motion[..., :3, :3] = np.eye(3) + s * self._k[sel] + c1 * self._k2[sel]
        motion[..., :3, 3] = (theta * prismatic)[..., None] * self._axis[sel]
        motion[..., 3, 3] = 1.0
        return self._origin[sel] @ motion

    def link_poses(self, q: np.ndarray, edges: tuple[_Edge, ...] | None = None) -> np.ndarray:
        """(B, L, 4, 4) ``T_root_from_link`` for a (B, n) or (n,) batch of configurations.
        With ``edges`` from ``edges_to`` only those links are computed; the rest are NaN."""
        local = self.joint_transforms(q)
        b = local.shape[0]
        poses = np.empty((b, len(self.link_names), 4, 4))
        if edges is None:
            edges = self._edges
        else:
            poses.fill(np.nan)
        poses[:, 0] = np.eye(4)
        for e in edges:
            step = local[:, e.joint]
            if e.reverse:
                step = _invert_batch(step)
            np.matmul(poses[:, e.from_link], step, out=poses[:, e.to_link])
        return poses


def _invert_batch(t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    rt = np.swapaxes(t[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


class CapsuleSet:
    """The robot's collision geometry as segments in link frames.

    A capsule runs along its geometry frame's +z from the frame origin, ``length_m``
    between hemisphere centres; a sphere is a capsule of length 0. ``segments(poses)``
    maps them into the tree's root frame."""

    def __init__(self, geometry: Sequence[CollisionGeometry], tree: KinematicTree) -> None:
        links, a, b, r = [], [], [], []
        for g in geometry:
            if g.link_name not in tree.link_index:
                raise ValueError(f"collision link {g.link_name!r} not reachable from {tree.root}")
            xyz, rpy = g.origin_xyz_rpy[:3], g.origin_xyz_rpy[3:]
            length = g.shape.length_m if g.shape.shape == "capsule" else 0.0
            start = np.asarray(xyz, dtype=float)
            links.append(g.link_name)
            a.append(start)
            b.append(start + rpy_to_matrix(rpy)[:, 2] * length)
            r.append(g.shape.radius_m)
        self.links: tuple[str, ...] = tuple(links)
        self.link_idx = np.array([tree.link_index[n] for n in links], dtype=np.intp)
        self.local_a = np.array(a, dtype=float).reshape(-1, 3)
        self.local_b = np.array(b, dtype=float).reshape(-1, 3)
        self.radius = np.array(r, dtype=float)

    def __len__(self) -> int:
        return len(self.links)

    def segments(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Endpoints ``(B, G, 3)`` each, in the root frame, from ``link_poses`` output."""
        t = poses[:, self.link_idx]  # (B, G, 4, 4)
        rot, trans = t[..., :3, :3], t[..., :3, 3]
        start = np.einsum("bgij,gj->bgi", rot, self.local_a) + trans
        end = np.einsum("bgij,gj->bgi", rot, self.local_b) + trans
        return start, end
