"""What ``openral run --out DIR`` writes: plan.json, report.json and the pictures."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import TYPE_CHECKING

from openral_cfg.atomic import write_bytes_atomically
from openral_cfg.compiler.plan import RuntimePlan, plan_to_json
from openral_cfg.contracts.report import RunReport

if TYPE_CHECKING:
    from openral_cfg.runner.inprocess import RunOutcome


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


