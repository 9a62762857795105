"""What ``openral run --out DIR`` writes: plan.json, report.json and the pictures.

DIR holds one run's set, never a mix (issue 18). Before the run starts, ``out_problem``
refuses a DIR this run could not write (OR525, exit 1, nothing run), and
``clear_outputs`` removes the files of an earlier run (``OUTPUT_NAMES`` only; anything
else in DIR is the user's and stays), saying which on stderr. They are removed, not moved
aside: the earlier set is reproducible from its plan.json, and a moved-aside copy would
be one more stale file to mislead. Removed *before* the run, so a run that then faults
or is refused leaves no earlier report that looks like its own.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from openral_cfg.atomic import write_bytes_atomically
from openral_cfg.compiler.plan import RuntimePlan, plan_to_json
from openral_cfg.contracts.report import RunReport

if TYPE_CHECKING:
    from openral_cfg.runner.inprocess import RunOutcome


# Every file --out ever writes; only these are removed as an earlier run's.
OUTPUT_NAMES = ("plan.json", "report.json", "detection.png", "grab.png")


def out_problem(out_dir: Path) -> str | None:
    """Why ``out_dir`` cannot take this run's outputs, or None. Tried, not inferred from
    mode bits (root ignores them; a read-only mount does not show in them): a probe file
    is created and removed in DIR, or in its nearest existing ancestor if DIR is new."""
    folder = out_dir
    while not folder.exists() and not folder.is_symlink() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        return (f"{out_dir} exists and is not a folder" if folder == out_dir
                else f"{folder} is not a folder, so {out_dir} cannot be made")
    if folder == out_dir:
        for name in OUTPUT_NAMES:
            target = out_dir / name
            if target.is_dir() and not target.is_symlink():
                return f"{target} is a folder, where this run writes a file"
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".openral-probe.")
    except OSError as exc:
        return f"cannot write in {folder}: {exc.strerror or exc}"
    os.close(fd)
    os.unlink(probe)
    return None


def clear_outputs(out_dir: Path) -> list[str]:
    """Remove the outputs of an earlier run from ``out_dir``; the names removed."""
    removed = []
    for name in OUTPUT_NAMES:
        target = out_dir / name
        if target.is_symlink() or target.is_file():
            target.unlink()
            removed.append(name)
    return removed


def write_outputs(out_dir: Path, plan: RuntimePlan, outcome: RunOutcome) -> list[Path]:
    """plan.json, report.json, (when the detection camera produced an image)
    detection.png and (with --grab) grab.png; returns the paths written."""
    from openral_cfg.runner.overlay import render_overlay

    # Everything is rendered before anything is written, so a failure while rendering
    # leaves the folder as it was; each file is then replaced atomically.
    files: dict[str, bytes] = {"plan.json": plan_to_json(plan).encode("utf-8")}
    if outcome.report is not None:
        files["report.json"] = report_to_json(outcome.report).encode("utf-8")
    if outcome.detection_image is not None and outcome.report is not None:
        png = io.BytesIO()
        render_overlay(outcome.detection_image, outcome.detections,
                       outcome.report.detected_objects, outcome.image_from_map).save(png, "PNG")
        files["detection.png"] = png.getvalue()
    if outcome.grab_image is not None:
        from PIL import Image as PilImage

        png = io.BytesIO()
        PilImage.fromarray(outcome.grab_image).save(png, "PNG")
        files["grab.png"] = png.getvalue()
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in files.items():
        write_bytes_atomically(out_dir / name, data)
        written.append(out_dir / name)
    return written


def report_to_json(report: RunReport) -> str:
    return json.dumps(report.model_dump(mode="json"), indent=2, sort_keys=True) + "\n"


