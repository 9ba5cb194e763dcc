"""A reproducible subset of a simulated test split, regenerated from the dataset's provenance.

The shipped model's card states its metrics on the whole simulated test split and, in
``evaluation.json``, on a handful of test frames named by (sequence, frame). Those frames can be
simulated again from the seeds recorded in the dataset (``data/prepare.py`` builds each row with
``simulate_frame``), so anyone, CI included, can check the card's numbers without the 10,000-frame
dataset.
"""

from __future__ import annotations

import numpy as np

from ..data.bev import BEVParams
from ..data.prepare import FrameProcessor, PrepareOptions, SimulationPlan, sequence_simulator, simulate_frame
from ..grid import PolarGrid
from ..radar.adc import samples_to_cube
from ..radar.cfar import OSCFARDetector, OSCFARParams
from ..radar.rah import RAHParams
from .evaluate import ground_truth_points
from .metrics import frame_metrics, summarize


def choose_frames(meta, per_scene: int = 6, frame_step: int = 20) -> list[dict]:
    """The first test sequence of each scene kind, frames 0, step, 2 step, ..."""
    chosen = []
    seen = set()
    for sequence in meta.sequences:
        if sequence.split != "test" or sequence.scene in seen:
            continue
        seen.add(sequence.scene)
        frames = list(range(0, sequence.num_frames, frame_step))[:per_scene]
        chosen += [{"sequence": sequence.id, "scene": sequence.scene, "frame": f} for f in frames]
    return chosen


def provenance_record(meta) -> dict:
    """What regeneration needs from dataset.json."""
    return {
        "plan": meta.provenance["plan"],
        "grid": meta.grid.to_dict(),
        "rah_params": meta.rah_params,
        "bev_params": meta.bev_params,
    }


def regenerate(record: dict, frames: list[dict]):
    """``[(frame spec, int16 samples, rah, bev)]`` simulated again from the provenance record."""
    plan = SimulationPlan(**record["plan"])
    specs = {spec["name"]: spec for spec in plan.sequences()}
    bev_record = dict(record["bev_params"])
    options = PrepareOptions(
        grid=PolarGrid.from_dict(record["grid"]),
        rah_params=RAHParams.from_dict(record["rah_params"]),
        bev_params=BEVParams.from_dict(bev_record),
        max_pair_offset_s=float(bev_record.get("max_pair_offset_s", 0.05)),
        motion_compensation=bool(bev_record.get("motion_compensation", True)),
        lidar_voxel_m=float(bev_record.get("lidar_voxel_m", 0.05)),
        progress=False,
        preview=False,
    )
    rows = []
    simulators = {}
    for item in frames:
        name = item["sequence"]
        if name not in simulators:
            sim = sequence_simulator(specs[name])
            simulators = {name: (sim, FrameProcessor(sim.radar.config, sim.rig, options))}
        sim, processor = simulators[name]
        row = simulate_frame(sim, processor, options, int(item["frame"]))
        if row is None:
            raise ValueError(f"{name} frame {item['frame']} has no LiDAR scan within the pairing offset")
        frame, rah, bev, _ = row
        rows.append((item, frame.samples, rah, bev))
    return rows, options


def evaluate_rows(
    rows, options: PrepareOptions, cfar_params: dict, model_runner, teacher_runner=None, teacher_steps: int = 18
):
    """Per-method summaries (dicts) on regenerated rows, the same way ``radar-diffusion evaluate`` scores them."""
    from ..data.simulator import RadarSimulator

    config = RadarSimulator().config
    from ..radar.rah import RAHBuilder

    detector = OSCFARDetector(RAHBuilder(config, options.grid, options.rah_params), OSCFARParams(**cfar_params))
    metrics = {"OS-CFAR": [], "CD (1 step)": []}
    if teacher_runner is not None:
        metrics[f"EDM (Heun {teacher_steps})"] = []
    for _, samples, rah, bev in rows:
        truth = ground_truth_points(bev, options.grid)
        cube = samples_to_cube(samples, config.waveform)
        metrics["OS-CFAR"].append(frame_metrics(detector.detect(cube)[:, :2], truth))
        history = np.asarray(rah, dtype=np.float16).astype(np.float32)[None]  # stored as float16 in datasets
        probability = model_runner.predict(history, num_steps=1).probability
        metrics["CD (1 step)"].append(
            frame_metrics(options.grid.image_to_points(probability, model_runner.metadata.threshold)[:, :2], truth)
        )
        if teacher_runner is not None:
            probability = teacher_runner.predict(history, num_steps=teacher_steps).probability
            metrics[f"EDM (Heun {teacher_steps})"].append(
                frame_metrics(
                    options.grid.image_to_points(probability, teacher_runner.metadata.threshold)[:, :2], truth
                )
            )
    return {name: summarize(values).to_dict() for name, values in metrics.items()}
