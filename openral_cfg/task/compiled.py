"""Load the grab's compiled parts (``ik_descent``, ``voxel_clearance``) ahead of use.

A process's first call of a numba function costs about half a second even from the disk
cache (numba's own start), and importing numba as much again. The task controller loads
them when it is built, so that the grab's planning time is the planner's, never the
loader's.
"""

from __future__ import annotations

import numpy as np


def load() -> None:
    """Import the compiled modules and call each entry point once on a tiny input."""
    from openral_cfg.task import ik_descent, voxel_clearance

    one = np.ones(1)
    chain = (np.eye(4)[None].copy(), np.zeros(1, dtype=np.intp), one, np.zeros(1),
             np.array([[0.0, 0.0, 1.0]]), np.zeros((1, 3, 3)), np.zeros((1, 3, 3)))
    ik_descent.descend(np.zeros(1), np.zeros(1), np.eye(4), *chain,
                       np.zeros(1, dtype=np.intp), np.array([[0.0, 0.0, 1.0]]),
                       np.ones(1, dtype=bool), np.zeros(1, dtype=np.intp), np.zeros(3),
                       -one, one, 1, 1e-3, 1e-2, 1)
    seg = np.zeros((1, 3))
    occ = np.zeros((1, 1, 1), dtype=np.uint8)
    voxel_clearance.grid_clearance(seg, seg, one, occ, np.zeros(3), 0.05, 0.01)
    voxel_clearance.cells_clearance(seg, seg, one, occ, np.zeros(3), 0.05, 0.01,
                                    np.zeros((1, 1, 1)))
