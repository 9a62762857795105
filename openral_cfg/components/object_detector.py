"""object_detector (sim): 2-D boxes from the simulator's segmentation of one RGB camera.

It runs on ``params.sensor_id`` only (the plan's detection camera) and stamps every
detection with that sensor_id and the IMAGE's stamp, so the lifter resolves the right
intrinsics and the camera pose at the moment of exposure (ADR-0052 cause 3).

Boxes: ``bbox_xyxy = [x0, y0, x1, y1)`` in pixels of the detector's image, x1/y1
EXCLUSIVE: a mask covering columns 10..19 gives x0 = 10, x1 = 20, so x1 - x0 is the
width in pixels. Only labelled objects with at least ``min_visible_pixels`` visible
pixels are reported (confidence grows with the visible area, capped at 0.99).

Noise, for robustness tests (all off by default): box corners jitter by N(0,
box_jitter_px); each true detection drops with ``drop_probability``; a Poisson number
of false positives (mean ``false_positive_rate`` per image) with random boxes and
labels. The generator is numpy's PCG64 seeded from (ctx.seed, crc32 of the component
name), so a run is reproducible and two detectors never share a stream.

Only the segmentation is sim-side ground truth and it ends here: no 3-D information
leaves this component, the world state has to lift the boxes against the voxel map.
"""

from __future__ import annotations

import numpy as np

from openral_cfg.contracts.messages import Detection2D, Detections, Image, Segmentation
from openral_cfg.kinds.object_detector import ObjectDetectorParams
from openral_cfg.runtime.component import Component


def boxes_from_segmentation(ids: np.ndarray, labels: dict[int, str], min_pixels: int
                            ) -> list[tuple[str, tuple[float, float, float, float], int]]:
    """(label, [x0, y0, x1, y1) exclusive, pixel count) per label id with enough pixels.
    One pass over the image: per-id counts and extreme rows/columns by ufunc reductions."""
    h, w = ids.shape
    flat = ids.ravel().astype(np.int64)
    n_ids = int(flat.max(initial=0)) + 1
    counts = np.bincount(flat, minlength=n_ids)
    rows = np.repeat(np.arange(h), w)
    cols = np.tile(np.arange(w), h)
    big = np.iinfo(np.int64).max
    x0 = np.full(n_ids, big)
    y0 = np.full(n_ids, big)
    x1 = np.full(n_ids, -1)
    y1 = np.full(n_ids, -1)
    np.minimum.at(x0, flat, cols)
    np.minimum.at(y0, flat, rows)
    np.maximum.at(x1, flat, cols)
    np.maximum.at(y1, flat, rows)
    out = []
    for k in sorted(labels):  # one entry per labelled object, not per pixel
        if 0 < k < n_ids and counts[k] >= min_pixels:
            box = (float(x0[k]), float(y0[k]), float(x1[k] + 1), float(y1[k] + 1))
            out.append((labels[k], box, int(counts[k])))
    return out


def _clip_box(box: np.ndarray, w: int, h: int) -> tuple[float, float, float, float] | None:
    x0, y0, x1, y1 = np.clip(box, [0, 0, 0, 0], [w, h, w, h])
    if x1 - x0 < 1 or y1 - y0 < 1:
        return None
    return float(x0), float(y0), float(x1), float(y1)


class ObjectDetector(Component[ObjectDetectorParams]):
    params_model = ObjectDetectorParams

    def start(self) -> None:
        p = self.params
        self._images = self.ports.subscribe(p.image_topic)
        self._segs = self.ports.subscribe(p.segmentation_topic)
        self._out = self.ports.publisher(p.detections_topic)
        self._pending: dict[float, Image] = {}
        self.published = 0

    def step(self, t: float) -> None:
        for img in self._images.drain():
            if img.sensor == self.params.sensor_id:
                self._pending[float(img.stamp)] = img
        for seg in self._segs.drain():
            img = self._pending.pop(float(seg.stamp), None)
            if img is None or seg.sensor != self.params.sensor_id:
                continue  # only a segmentation paired with its own image is used
            self._out.publish(self.detect(img, seg))
            self.published += 1
        # Images whose segmentation never came: keep the last few only.
        for stamp in sorted(self._pending)[:-4]:
            del self._pending[stamp]

    def detect(self, img: Image, seg: Segmentation) -> Detections:
        p = self.params
        h, w = img.data.shape[:2]  # boxes are in the image's pixels
        sh, sw = seg.ids.shape
        scale = np.array([w / sw, h / sh, w / sw, h / sh])  # 1 unless rendered apart
        dets: list[Detection2D] = []
        for label, box, pixels in boxes_from_segmentation(seg.ids, seg.labels,
                                                          p.min_visible_pixels):
            if p.drop_probability > 0 and self.rng.random() < p.drop_probability:
                continue
            arr = np.asarray(box) * scale
            if p.box_jitter_px > 0:
                arr = arr + self.rng.normal(0.0, p.box_jitter_px, 4)
            clipped = _clip_box(arr, w, h)
            if clipped is None:
                continue
            conf = min(0.99, 0.5 + 0.5 * pixels / (pixels + 1000.0))
            dets.append(self._det(label, conf, clipped, img, w, h))
        if p.false_positive_rate > 0:
            names = sorted(set(seg.labels.values())) or ["object"]
            for _ in range(int(self.rng.poisson(p.false_positive_rate))):
                x0, y0 = self.rng.uniform(0, w - 8), self.rng.uniform(0, h - 8)
                bw, bh = self.rng.uniform(8, w / 4), self.rng.uniform(8, h / 4)
                clipped = _clip_box(np.array([x0, y0, x0 + bw, y0 + bh]), w, h)
                if clipped is not None:
                    label = names[int(self.rng.integers(len(names)))]
                    dets.append(self._det(label, float(self.rng.uniform(0.3, 0.6)), clipped,
                                          img, w, h))
        return Detections(stamp=img.stamp, sensor_id=p.sensor_id, detections=tuple(dets))

    def _det(self, label, conf, box, img: Image, w: int, h: int) -> Detection2D:
        return Detection2D(label=label, confidence=float(conf), bbox_xyxy=box,
                           sensor_id=self.params.sensor_id, stamp=img.stamp,
                           image_width=w, image_height=h)
