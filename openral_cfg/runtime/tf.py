"""TF buffer: a tree of stamped transforms with bounded history and exact lookups.

Each frame has at most one parent (a tree, as in ROS). An edge keeps its transforms in
stamp order for ``history_s`` seconds; a lookup interpolates between the two stamps that
bracket the requested time (linear translation, slerp rotation). A lookup never quietly
returns the latest value for a time the buffer cannot answer: that silent fallback is
how a detection gets lifted with a camera pose from a different moment. Instead:

- older than the oldest kept stamp            -> TfExtrapolationError
- newer than the newest stamp + tolerance_s   -> TfExtrapolationError
- within tolerance_s past the newest stamp    -> the newest transform (the bridge and the
  simulator publish at their own rates, so "now" can be a tick past the last broadcast)
- frames in different trees / unknown frames  -> TfConnectivityError

Static transforms (``static=True``) hold at every time.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

from openral_cfg.contracts.messages import TransformStamped
from openral_cfg.geometry import interpolate_transform, invert_transform


class TfError(LookupError):
    """Base class: no transform could be given for the request."""


class TfExtrapolationError(TfError):
    """The stamp lies outside what the buffer holds for some edge on the path."""


class TfConnectivityError(TfError):
    """The two frames are not connected (unknown frame or separate trees)."""


class TfTreeError(TfError):
    """A transform would give a frame a second parent or close a loop."""


@dataclass
class _Edge:
    """Transforms T_parent_from_child for one child frame, stamps ascending."""

    parent: str
    static: bool = False
    stamps: list[float] = field(default_factory=list)
    matrices: list[np.ndarray] = field(default_factory=list)

    def insert(self, stamp: float, matrix: np.ndarray, history_s: float) -> None:
        i = bisect.bisect_left(self.stamps, stamp)
        if i < len(self.stamps) and self.stamps[i] == stamp:
            self.matrices[i] = matrix  # a re-broadcast at the same stamp replaces
        else:
            self.stamps.insert(i, stamp)
            self.matrices.insert(i, matrix)
        # Drop everything older than history_s before the newest stamp (bounded memory).
        cut = bisect.bisect_left(self.stamps, self.stamps[-1] - history_s)
        if cut:
            del self.stamps[:cut]
            del self.matrices[:cut]


class TfBuffer:
    def __init__(self, history_s: float = 10.0, tolerance_s: float = 0.05) -> None:
        if history_s <= 0 or tolerance_s < 0:
            raise ValueError("history_s must be > 0 and tolerance_s >= 0")
        self.history_s = history_s
        self.tolerance_s = tolerance_s
        self._edges: dict[str, _Edge] = {}  # keyed by child frame

    # -- writing -------------------------------------------------------------------
    def set_transform(self, ts: TransformStamped, static: bool = False) -> None:
        matrix = np.asarray(ts.matrix, dtype=float)
        if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
            raise ValueError(f"transform {ts.parent}->{ts.child} must be a finite 4x4 matrix")
        if ts.parent == ts.child:
            raise TfTreeError(f"frame {ts.child!r} cannot be its own parent")
        edge = self._edges.get(ts.child)
        if edge is None:
            if ts.child in self._ancestors(ts.parent):
                raise TfTreeError(f"{ts.parent}->{ts.child} would close a loop in the tree")
            edge = self._edges[ts.child] = _Edge(parent=ts.parent, static=static)
        elif edge.parent != ts.parent:
            raise TfTreeError(
                f"frame {ts.child!r} already has parent {edge.parent!r}, not {ts.parent!r}"
            )
        if edge.static or static:
            edge.static = True
            edge.stamps, edge.matrices = [ts.stamp], [matrix]
            return
        edge.insert(float(ts.stamp), matrix, self.history_s)

    # -- reading -------------------------------------------------------------------
    def frames(self) -> frozenset[str]:
        return frozenset(self._edges) | frozenset(e.parent for e in self._edges.values())

    def parent(self, frame: str) -> str | None:
        edge = self._edges.get(frame)
        return edge.parent if edge else None

    def lookup(self, target: str, source: str, stamp: float) -> np.ndarray:
        """T_target_from_source at ``stamp`` (maps points in source to target)."""
        if target == source:
            if target not in self.frames():
                raise TfConnectivityError(f"unknown frame {target!r}")
            return np.eye(4)
        up_source = self._ancestors(source)
        up_target = self._ancestors(target)
        common = next((f for f in up_source if f in set(up_target)), None)
        if common is None:
            raise TfConnectivityError(
                f"no path between {target!r} and {source!r} (known frames: "
                f"{', '.join(sorted(self.frames())) or 'none'})"
            )
        t_common_from_source = self._chain(up_source, common, stamp)
        t_common_from_target = self._chain(up_target, common, stamp)
        return invert_transform(t_common_from_target) @ t_common_from_source

    def can_transform(self, target: str, source: str, stamp: float) -> bool:
        try:
            self.lookup(target, source, stamp)
        except TfError:
            return False
        return True

    # -- internals -----------------------------------------------------------------
    def _ancestors(self, frame: str) -> list[str]:
        """frame, its parent, ..., up to the root."""
        chain = [frame]
        while (edge := self._edges.get(chain[-1])) is not None:
            chain.append(edge.parent)
        return chain

    def _chain(self, path: list[str], stop: str, stamp: float) -> np.ndarray:
        """T_stop_from_path[0], composing edges from path[0] up to ``stop``."""
        out = np.eye(4)
        for child in path[: path.index(stop)]:
            out = self._at(child, stamp) @ out
        return out

    def _at(self, child: str, stamp: float) -> np.ndarray:
        edge = self._edges[child]
        if edge.static:
            return edge.matrices[0]
        stamps = edge.stamps
        label = f"{edge.parent}->{child}"
        if stamp < stamps[0]:
            raise TfExtrapolationError(
                f"{label}: stamp {stamp:.4f} is older than the oldest kept transform "
                f"({stamps[0]:.4f}; history {self.history_s:g} s)"
            )
        if stamp > stamps[-1]:
            if stamp - stamps[-1] > self.tolerance_s:
                raise TfExtrapolationError(
                    f"{label}: stamp {stamp:.4f} is {stamp - stamps[-1]:.4f} s past the newest "
                    f"transform ({stamps[-1]:.4f}; tolerance {self.tolerance_s:g} s)"
                )
            return edge.matrices[-1]
        i = bisect.bisect_left(stamps, stamp)
        if stamps[i] == stamp:
            return edge.matrices[i]
        t0, t1 = stamps[i - 1], stamps[i]
        return interpolate_transform(edge.matrices[i - 1], edge.matrices[i],
                                     (stamp - t0) / (t1 - t0))
