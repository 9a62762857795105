"""`openral bench lift`: latency and accuracy of the object lift (runtime/lifter.py).

Dataset (docs/lift-dataset.md): the default kitchen run of panda_mobile with
--enable-octomap --no-enable-octomap-kernel-check --enable-object-detector, stepped for
``--sim-seconds``. Real depth from the sim -> octomap_server -> voxel_bridge grid; the
real detections of the detector camera; TF at the detection stamp; ground truth from
MuJoCo (SimWorld.ground_truth, the centre of each object's geom bounding box).

Scaling to ``--voxels N``: the grid holds a few thousand occupied cells, so distractor
voxels are added on the same 5 cm lattice until there are N: 80 % outside the camera's
view (behind it or beside the frustum, as most of a large map is for any one camera) and
20 % in view but BEHIND the visible surfaces (real voxels pushed 0.3-2 m further along
their viewing ray), which the z-buffer must reject. They never change a correct lift;
the accuracy figures are therefore the kitchen's own. Boxes are repeated cyclically to
``--detections M`` if the frame has fewer.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import typer

from openral_cfg.geometry import Pinhole
from openral_cfg.perception.lifter import (
    BoxQuery,
    LiftConfig,
    LiftResult,
    lift_boxes,
    scale_box,
    voxel_set_from_points,
)

if TYPE_CHECKING:  # MuJoCo-side types only; the module imports them late (MUJOCO_GL)
    from openral_cfg.contracts.messages import Detections, Segmentation, VoxelGrid
    from openral_cfg.kinds.world_state import LiftCamera, WorldStateParams
    from openral_cfg.runtime.component import RuntimeContext
    from openral_cfg.sim.world import SimWorld



@dataclass(frozen=True)
class LiftDataset:
    occupied_centers_base: np.ndarray  # (n, 3)
    resolution: float
    intrinsics: np.ndarray  # [fx, fy, cx, cy, width, height]
    t_cam_from_base: np.ndarray  # (4, 4), at the detection stamp
    t_map_from_base: np.ndarray  # (4, 4), at the detection stamp
    boxes: np.ndarray  # (m, 4) pixel [x0, y0, x1, y1), x1/y1 exclusive
    labels: np.ndarray  # (m,) str
    image_size: tuple[int, int]
    gt_centers_map: np.ndarray  # (m, 3)
    visible_fraction: np.ndarray  # (m,) visible / unoccluded pixels, NaN if unknown

    @property
    def camera(self) -> Pinhole:
        fx, fy, cx, cy, w, h = (float(v) for v in self.intrinsics)
        return Pinhole(int(w), int(h), fx, fy, cx, cy)

    def queries(self) -> list[BoxQuery]:
        return [BoxQuery(str(lab), (float(b[0]), float(b[1]), float(b[2]), float(b[3])),
                         self.image_size) for lab, b in zip(self.labels, self.boxes, strict=True)]

    def save(self, path: Path) -> None:
        np.savez(path, occupied_centers_base=self.occupied_centers_base,
                 intrinsics=self.intrinsics, T_cam_from_base=self.t_cam_from_base,
                 T_map_from_base=self.t_map_from_base, boxes=self.boxes,
                 labels=self.labels.astype(str), gt_centers_map=self.gt_centers_map,
                 resolution=np.float64(self.resolution),
                 image_size=np.array(self.image_size), visible_fraction=self.visible_fraction)


def collect_kitchen(sim_seconds: float = 2.0, seed: int = 0, robots_dir: Path | None = None,
                    scenes_dir: Path | None = None) -> list[LiftDataset]:
    """Run the default kitchen plan; one dataset per detection frame that had a grid.
    Robots and scenes default as for every command (resources.py): ./robots, else the
    bundled examples."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco
    from openral_cfg.compose import compile_robot
    from openral_cfg.contracts.options import LaunchOptions
    from openral_cfg.kinds import object_detector, sim_sensor_bridge, world_state
    from openral_cfg.kinds.object_detector import ObjectDetectorParams
    from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams
    from openral_cfg.kinds.world_state import WorldStateParams
    from openral_cfg.runtime.bus import Bus
    from openral_cfg.runtime.component import RuntimeContext
    from openral_cfg.runtime.executor import build
    from openral_cfg.runtime.tf import TfBuffer
    from openral_cfg.safety.verification import PlanVerification
    from openral_cfg.trust import verify_for_run

    options = LaunchOptions(scene="kitchen", enable_octomap=True,
                            enable_octomap_kernel_check=False, enable_object_detector=True)
    compiled = compile_robot("panda_mobile", robots_dir, options, scene_given=True,
                             scenes_dir=scenes_dir)
    plan = compiled.plan
    if plan is None or compiled.scenes_dir is None:
        raise RuntimeError(f"kitchen plan rejected: {compiled.diagnostics}")
    robots_dir, scenes_dir = compiled.robots_dir, compiled.scenes_dir
    det_node = plan.component(object_detector.KIND.name)
    ws_node = plan.component(world_state.KIND.name)
    assert det_node is not None and ws_node is not None
    det_p, ws_p = det_node.typed(ObjectDetectorParams), ws_node.typed(WorldStateParams)
    lift_cam = next(c for c in ws_p.cameras if c.sensor_id == det_p.sensor_id)
    bridge_node = plan.component(sim_sensor_bridge.KIND.name)
    assert bridge_node is not None
    mjcf_cam = next(c.mjcf_camera for c in bridge_node.typed(SimSensorBridgeParams).cameras
                    if c.sensor == det_p.sensor_id)
    bus = Bus()
    token = verify_for_run(plan, robots_dir)
    if not isinstance(token, PlanVerification):
        raise typer.BadParameter("; ".join(d.message for d in token))
    ctx = RuntimeContext(bus=bus, tf=TfBuffer(), seed=seed, robots_dir=robots_dir,
                         scenes_dir=scenes_dir, plan_hash=plan.plan_hash, verification=token)
    executor = build(plan, ctx)
    dets = bus.subscribe(det_p.detections_topic, "bench_lift")
    frames: list[LiftDataset] = []

    def on_tick(t: float) -> None:
        grid = bus.latest(ws_p.voxels_topic)
        for msg in dets.drain():
            if grid is None or grid.status != "ok" or not msg.detections:
                continue
            seg = bus.latest(det_p.segmentation_topic)
            frames.append(_frame(ctx, ws_p, lift_cam, grid, msg, seg, mjcf_cam))

    with executor:
        result = executor.run(sim_seconds, on_tick=on_tick)
    if not result.ok:
        raise RuntimeError(f"kitchen run failed: {result.fault}")
    if not frames:
        raise RuntimeError("the kitchen run produced no detection frame with a voxel grid")
    return frames


def _frame(ctx: RuntimeContext, ws_p: WorldStateParams, lift_cam: LiftCamera, grid: VoxelGrid,
           msg: Detections, seg: Segmentation | None, mjcf_cam: str) -> LiftDataset:
    """One detection frame: grid centres in base at the detection stamp, TF, truth."""
    from openral_cfg.geometry import invert_transform, transform_points
    from openral_cfg.perception.voxels import grid_centres

    stamp = msg.stamp
    tf = ctx.tf
    t_cam_from_base = tf.lookup(lift_cam.frame_id, ws_p.base_frame, stamp)
    t_map_from_base = tf.lookup(ws_p.map_frame, ws_p.base_frame, stamp)
    t_map_from_grid = tf.lookup(ws_p.map_frame, grid.frame_id, grid.stamp)
    centres = transform_points(invert_transform(t_map_from_base) @ t_map_from_grid,
                               grid_centres(grid.occupancy, grid.origin, grid.resolution))
    world = ctx.sim.world
    truth = world.ground_truth()
    dets = msg.detections
    k = lift_cam.intrinsics
    seen = _visible_fraction(world, seg, mjcf_cam) if seg is not None and \
        seg.stamp == stamp else {}
    return LiftDataset(
        occupied_centers_base=centres, resolution=float(grid.resolution),
        intrinsics=np.array([k.fx, k.fy, k.cx, k.cy, k.width, k.height], dtype=float),
        t_cam_from_base=t_cam_from_base, t_map_from_base=t_map_from_base,
        boxes=np.array([d.bbox_xyxy for d in dets], dtype=float),
        labels=np.array([d.label for d in dets]),
        image_size=(dets[0].image_width, dets[0].image_height),
        gt_centers_map=np.array([truth[d.label] for d in dets]),
        visible_fraction=np.array([seen.get(d.label, np.nan) for d in dets]),
    )


def _visible_fraction(world: SimWorld, seg: Segmentation, mjcf_cam: str) -> dict[str, float]:
    """label -> visible pixels / pixels with every other geom hidden: the frame's own
    segmentation against one extra render per object in which every other geom is fully
    transparent (MuJoCo does not draw alpha-0 geoms)."""
    import mujoco

    model, data = world.model, world.data
    h, w = seg.ids.shape
    geom_rgba, mat_rgba = model.geom_rgba.copy(), model.mat_rgba.copy()
    out: dict[str, float] = {}
    with mujoco.Renderer(model, h, w) as renderer:
        renderer.enable_segmentation_rendering()
        try:
            for k, label in seg.labels.items():  # one render per object (six), not per pixel
                mine = world.geom_label_ids == k
                model.geom_rgba[~mine, 3] = 0.0
                model.mat_rgba[:, 3] = 0.0
                own = np.unique(model.geom_matid[mine & (model.geom_matid >= 0)])
                model.mat_rgba[own, 3] = 1.0
                renderer.update_scene(data, camera=world.camera_id(mjcf_cam))
                alone = renderer.render()[:, :, 0]
                full = int(np.isin(alone, np.flatnonzero(mine)).sum())
                out[label] = float((seg.ids == k).sum()) / full if full else float("nan")
                model.geom_rgba[:], model.mat_rgba[:] = geom_rgba, mat_rgba
        finally:
            model.geom_rgba[:], model.mat_rgba[:] = geom_rgba, mat_rgba
    return out


def scale_up(ds: LiftDataset, n_voxels: int, n_detections: int, seed: int = 0) -> LiftDataset:
    """Distractors (module doc) up to ``n_voxels``, boxes cycled up to ``n_detections``."""
    rng = np.random.default_rng(seed)
    real = np.asarray(ds.occupied_centers_base, dtype=np.float64)
    extra = max(n_voxels - real.shape[0], 0)
    res = ds.resolution
    n_behind = extra // 5 if real.shape[0] else 0
    t_base_from_cam = np.linalg.inv(ds.t_cam_from_base)
    cam_origin = t_base_from_cam[:3, 3]
    behind = np.zeros((0, 3))
    if n_behind:
        src = real[rng.integers(0, real.shape[0], n_behind)]
        ray = src - cam_origin
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        behind = src + ray * rng.uniform(0.3, 2.0, (n_behind, 1))
    # Outside the view: a shell behind the camera (optical z < 0), in base coordinates.
    n_out = extra - n_behind
    local = rng.uniform([-4.0, -3.0, -4.0], [4.0, 3.0, -0.2], (n_out, 3))
    outside = local @ t_base_from_cam[:3, :3].T + cam_origin
    distract = np.floor(np.concatenate([behind, outside]) / res) * res + res / 2.0
    centres = np.concatenate([real, distract])
    # Voxel bridges emit cells in grid (C) order; keep that memory coherence.
    order = np.lexsort((centres[:, 2], centres[:, 1], centres[:, 0]))
    centres = centres[order]
    m = ds.boxes.shape[0]
    idx = np.arange(max(n_detections, 1)) % max(m, 1)
    return LiftDataset(centres, res, ds.intrinsics, ds.t_cam_from_base, ds.t_map_from_base,
                       ds.boxes[idx], ds.labels[idx], ds.image_size, ds.gt_centers_map[idx],
                       ds.visible_fraction[idx])


def measure(ds: LiftDataset, repeats: int, cfg: LiftConfig | None = None) -> dict[str, float]:
    """Latency over ``repeats`` lift calls (all boxes at once), two input layouts timed
    alternately so both see the same machine load:

    - ``median_ms``/``p95_ms``: from the npz layout, (n, 3) float64 centres; every call
      reads the whole array (a chunked float32 depth pass) and gathers the voxels in
      front of the camera;
    - ``prepared_*``: from a VoxelSet (block-grouped float32 rows), which is how
      world_state calls it: it builds the set once per grid, not per detection frame
      (``index_build_ms``, here from points; world_state builds it from the dense grid
      by a reshape, ~1 ms for the kitchen grid, ~45 ms for a full 262,144-cell one).
    """
    cam, queries = ds.camera, ds.queries()
    centres = np.ascontiguousarray(ds.occupied_centers_base, dtype=np.float64)
    t0 = time.perf_counter()
    voxel_set = voxel_set_from_points(centres, ds.resolution)
    build_ms = (time.perf_counter() - t0) * 1e3
    times: list[float] = []
    prepared: list[float] = []
    results: list = []
    for _ in range(max(repeats, 1)):
        for data, sink in ((centres, times), (voxel_set, prepared)):
            t0 = time.perf_counter()
            results = lift_boxes(data, ds.resolution, cam, ds.t_cam_from_base,
                                 ds.t_map_from_base, queries, cfg)
            sink.append((time.perf_counter() - t0) * 1e3)
    errors = _errors(ds, results)
    return {
        "median_ms": statistics.median(times),
        "p95_ms": float(np.percentile(times, 95)),
        "prepared_median_ms": statistics.median(prepared),
        "prepared_p95_ms": float(np.percentile(prepared, 95)),
        "index_build_ms": build_ms,
        "median_error_m": statistics.median(errors) if errors else float("nan"),
        "p95_error_m": float(np.percentile(errors, 95)) if errors else float("nan"),
        "voxels": int(centres.shape[0]),
        "detections": len(queries),
        "lifted": sum(isinstance(r, LiftResult) for r in results),
        "scored": len(errors),
        "repeats": len(times),
    }


def _errors(ds: LiftDataset, results: list) -> list[float]:
    """Centre errors of the lifted boxes whose object is at least half visible."""
    half = np.nan_to_num(ds.visible_fraction, nan=1.0) >= 0.5
    return [float(np.linalg.norm(r.center_map - gt)) for r, gt, ok
            in zip(results, ds.gt_centers_map, half, strict=True)
            if ok and isinstance(r, LiftResult)]


def naive_errors(ds: LiftDataset) -> list[float]:
    """The occlusion-blind lift for comparison: the mean of every voxel in front of the
    camera whose centre projects into the box (what ignoring the z-buffer gives)."""
    cam = ds.camera
    t = ds.t_cam_from_base
    p = ds.occupied_centers_base @ t[:3, :3].T + t[:3, 3]
    front = p[:, 2] > 0.05
    z = np.where(front, p[:, 2], 1.0)
    u = cam.fx * p[:, 0] / z + cam.cx
    v = cam.fy * p[:, 1] / z + cam.cy
    t_map_from_cam = ds.t_map_from_base @ np.linalg.inv(t)
    out = []
    half = np.nan_to_num(ds.visible_fraction, nan=1.0) >= 0.5
    for q, gt, ok in zip(ds.queries(), ds.gt_centers_map, half, strict=True):
        b = scale_box(q, cam)
        inside = front & (u >= b[0]) & (u < b[2]) & (v >= b[1]) & (v < b[3])
        if ok and inside.any():  # one mask per box (ten), not per voxel
            c = p[inside].mean(axis=0)
            out.append(float(np.linalg.norm(t_map_from_cam[:3, :3] @ c
                                            + t_map_from_cam[:3, 3] - gt)))
    return out


def _max_shift(base: LiftDataset, scaled: LiftDataset) -> float:
    """Largest change of a lifted centre caused by the distractors (0 when the z-buffer
    and culling reject them all), over the base frame's boxes."""
    m = base.boxes.shape[0]
    args = (base.resolution, base.camera, base.t_cam_from_base, base.t_map_from_base,
            base.queries())
    plain = lift_boxes(base.occupied_centers_base, *args)
    noisy = lift_boxes(scaled.occupied_centers_base, *args)
    shifts = [float(np.linalg.norm(a.center_map - b.center_map)) for a, b in
              zip(plain[:m], noisy[:m], strict=True)
              if isinstance(a, LiftResult) and isinstance(b, LiftResult)]
    kinds_differ = any(type(a) is not type(b) for a, b in zip(plain, noisy, strict=True))
    return float("inf") if kinds_differ else max(shifts, default=0.0)


def accuracy_over(frames: list[LiftDataset], cfg: LiftConfig | None = None
                  ) -> dict[str, float]:
    """Centre error over every frame's objects that are at least half visible."""
    errors: list[float] = []
    naive: list[float] = []
    boxes = lifted = 0
    for ds in frames:
        results = lift_boxes(ds.occupied_centers_base, ds.resolution, ds.camera,
                             ds.t_cam_from_base, ds.t_map_from_base, ds.queries(), cfg)
        errors += _errors(ds, results)
        naive += naive_errors(ds)
        boxes += len(results)
        lifted += sum(isinstance(r, LiftResult) for r in results)
    return {
        "boxes": boxes,
        "lifted": lifted,
        "naive_median_error_m": statistics.median(naive) if naive else float("nan"),
        "median_error_m": statistics.median(errors) if errors else float("nan"),
        "p95_error_m": float(np.percentile(errors, 95)) if errors else float("nan"),
        "scored": len(errors),
        "voxels": int(frames[-1].occupied_centers_base.shape[0]),
    }


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("lift")
    def lift(
        voxels: Annotated[int, typer.Option(help="occupied voxels after scaling")] = 262_144,
        detections: Annotated[int, typer.Option(help="boxes per lift call")] = 10,
        fmt: Annotated[str, typer.Option("--format", help="text or json")] = "text",
        dump: Annotated[Path | None, typer.Option(help="write the dataset as .npz")] = None,
        repeats: Annotated[int, typer.Option(help="timed lift calls")] = 200,
        sim_seconds: Annotated[float, typer.Option(help="kitchen run before sampling")] = 2.0,
        seed: Annotated[int, typer.Option()] = 0,
    ) -> None:
        """Lift latency (median/p95 ms) and 3-D centre error (median/p95 m) in the kitchen."""
        if fmt not in ("text", "json"):
            raise typer.BadParameter("--format must be text or json")
        frames = collect_kitchen(sim_seconds, seed)
        base = frames[-1]
        accuracy = accuracy_over(frames)
        ds = scale_up(base, voxels, detections, seed)
        out = measure(ds, repeats)
        # Accuracy is reported on the kitchen frame itself (each object once); the scaled
        # set repeats boxes and only adds occluded / out-of-view voxels.
        out["median_error_m"] = accuracy["median_error_m"]
        out["p95_error_m"] = accuracy["p95_error_m"]
        out["kitchen_objects_scored"] = accuracy["scored"]
        out["kitchen_frames"] = len(frames)
        out["kitchen_boxes"] = accuracy["boxes"]
        out["kitchen_lifted"] = accuracy["lifted"]
        out["naive_median_error_m"] = accuracy["naive_median_error_m"]
        out["kitchen_voxels"] = accuracy["voxels"]
        out["scaled_max_shift_m"] = _max_shift(base, ds)
        if dump is not None:
            ds.save(dump)
        if fmt == "json":
            typer.echo(json.dumps(out, indent=2, sort_keys=True))
            return
        typer.echo(f"lift: {out['voxels']} voxels x {out['detections']} detections, "
                   f"{out['repeats']} calls")
        typer.echo(f"  latency  median {out['median_ms']:.3f} ms   p95 {out['p95_ms']:.3f} ms"
                   "  (float64 (n, 3) input)")
        typer.echo(f"           median {out['prepared_median_ms']:.3f} ms   p95 "
                   f"{out['prepared_p95_ms']:.3f} ms  (VoxelSet, as world_state calls it)")
        typer.echo(f"  error    median {out['median_error_m'] * 100:.2f} cm   p95 "
                   f"{out['p95_error_m'] * 100:.2f} cm  ({accuracy['scored']} object lifts in "
                   f"{len(frames)} kitchen frames; occlusion-blind median "
                   f"{out['naive_median_error_m'] * 100:.2f} cm)")
