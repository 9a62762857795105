"""detection.png: the detection camera's last image, its 2-D boxes, and the lifted 3-D
centres projected back into it (a visual check that the lift lands on the object).

Boxes (green) are the detector's ``bbox_xyxy``; a centre (magenta cross) is the world
object's map-frame ``xyz`` mapped by T_optical_from_map at the image stamp and the
pinhole intrinsics carried by the image (REP-103: z forward, x right, y down).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from PIL import Image as PILImage
from PIL import ImageDraw

from openral_cfg.contracts.messages import Image
from openral_cfg.contracts.report import DetectedObjectReport

BOX = (40, 220, 60)
CENTRE = (240, 40, 220)
CROSS_PX = 6


def project(points_map: np.ndarray, optical_from_map: np.ndarray, img: Image) -> np.ndarray:
    """(N, 2) pixel coordinates, NaN for points behind the camera."""
    p = points_map @ optical_from_map[:3, :3].T + optical_from_map[:3, 3]
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([img.fx * p[:, 0] / z + img.cx, img.fy * p[:, 1] / z + img.cy], axis=1)
    uv[z <= 1e-6] = np.nan
    return uv


def _label(draw: ImageDraw.ImageDraw, xy: tuple[float, float], text: str,
           colour: tuple[int, int, int]) -> None:
    """Text on a dark plate, so it stays legible over any background."""
    x0, y0, x1, y1 = draw.textbbox(xy, text)
    draw.rectangle((x0 - 2, y0 - 1, x1 + 2, y1 + 1), fill=(20, 20, 20))
    draw.text(xy, text, fill=colour)


def render_overlay(img: Image, detections: Any, objects: Sequence[DetectedObjectReport],
                   optical_from_map: np.ndarray | None) -> PILImage.Image:
    h, w = img.data.shape[:2]
    # Small sim images are upscaled (nearest, pixels stay honest) so labels are readable.
    k = max(1, 640 // max(w, 1))
    canvas = PILImage.fromarray(np.ascontiguousarray(img.data, dtype=np.uint8), "RGB")
    canvas = canvas.resize((w * k, h * k), PILImage.Resampling.NEAREST)
    draw = ImageDraw.Draw(canvas)
    for det in getattr(detections, "detections", ()):
        # Boxes are in the detector's image; rescale if it ran at another size.
        sx, sy = k * w / max(det.image_width, 1), k * h / max(det.image_height, 1)
        x0, y0, x1, y1 = det.bbox_xyxy
        draw.rectangle((x0 * sx, y0 * sy, x1 * sx, y1 * sy), outline=BOX, width=2)
        _label(draw, (x0 * sx + 2, max(y0 * sy - 13, 0)), f"{det.label} {det.confidence:.2f}",
               BOX)
    if optical_from_map is not None and objects:
        uv = k * project(np.array([o.xyz for o in objects], dtype=float), optical_from_map, img)
        for (u, v) in uv:
            if not (np.isfinite(u) and np.isfinite(v)) or not (0 <= u < k * w and 0 <= v < k * h):
                continue
            draw.line((u - CROSS_PX, v, u + CROSS_PX, v), fill=CENTRE, width=3)
            draw.line((u, v - CROSS_PX, u, v + CROSS_PX), fill=CENTRE, width=3)
    _label(draw, (6, k * h - 16), "green: 2-D detections   magenta +: lifted 3-D centres",
           (230, 230, 230))
    return canvas
