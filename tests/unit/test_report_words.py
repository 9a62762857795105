"""The run's text report says the kernel's E-stop and refusals in words, not as a dict."""

from __future__ import annotations

import math

from openral_cfg.contracts.report import EStop, estop_sentence, refused_words

HALF = 0.05 * math.sqrt(3) / 2  # half a 5 cm voxel's diagonal


def test_a_world_estop_in_the_kernels_terms() -> None:
    """min_distance_m is the kernel's clearance (centre distance - half diagonal): the
    sentence adds the half diagonal back to both sides of the kernel's test."""
    e = EStop(triggered=True, step=1, sim_time=0.0, kind="world", links=("panda_link7",),
              min_distance_m=-0.0091, cell=(16, 25, 20), margin_m=0.02,
              voxel_half_diagonal_m=HALF, detail="panda_link7 within 0.02 m of ...")
    assert estop_sentence(e) == (
        "E-stop at step 1 (t=0.000 s): panda_link7 is 3.4 cm from a voxel (cell 16, 25, 20); "
        "the margin is 6.3 cm (2.0 cm plus half a 5.0 cm voxel's diagonal)")


def test_other_estops_say_their_detail() -> None:
    self_hit = EStop(triggered=True, step=7, sim_time=0.12, kind="self",
                     links=("panda_link2", "panda_link5"), min_distance_m=-0.012,
                     detail="panda_link2 and panda_link5 overlap at the commanded configuration")
    assert estop_sentence(self_hit) == (
        "E-stop at step 7 (t=0.120 s): panda_link2 and panda_link5 overlap at the commanded "
        "configuration (by 1.2 cm)")
    # A report written before the margin was recorded: the kernel's own words.
    old = EStop(triggered=True, step=1, sim_time=0.0, kind="world", links=("l7",),
                min_distance_m=-0.01, detail="l7 within 0.02 m of occupied cell (1, 2, 3)")
    assert estop_sentence(old).endswith(": l7 within 0.02 m of occupied cell (1, 2, 3)")


def test_refusals_in_words() -> None:
    assert refused_words({}) == ""
    assert refused_words({"estopped": 200, "world": 1}) == \
        ", 201 refused (200 while E-stopped, 1 world voxel hit)"
    assert refused_words({"no_grid": 3, "nan": 3, "future_kind": 1}) == \
        ", 7 refused (3 no usable joint state, 3 no voxel grid yet, 1 future_kind)"
