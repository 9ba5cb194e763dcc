"""``radar-diffusion demo``: the main job on this machine.

Simulated ColoRadar frames (a hallway sequence) are published at 10 Hz on /dca_node/data_cube;
radar_diffusion_node (a subprocess, the installed parameter file, the shipped default model)
turns them into /dense_points. Prints a summary (clouds received, points per cloud,
latency p50 / p95, the node's diagnostics) and writes a PNG of the last frame: RAH, predicted BEV,
dense points against the simulated LiDAR. ``--frontend-only`` runs just the RAH and OS-CFAR on one
frame, without ROS.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    parser.add_argument("--scene", default="hallway", help="scene kind (hallway, lab, classroom, mine, outdoor)")
    parser.add_argument("--frames", type=int, default=50, help="frames to stream (default 50, 5 s at 10 Hz)")
    parser.add_argument("--rate", type=float, default=10.0, help="frame rate in Hz (default 10)")
    parser.add_argument("--seed", type=int, default=21)
    parser.add_argument("--frontend-only", action="store_true", help="RAH and OS-CFAR of one simulated frame, no node")


def frontend_only(args) -> int:
    from ..data.scenes import make_scene
    from ..data.simulator import SequenceParams, SequenceSimulator
    from ..eval.figures import save_rah_figure
    from ..radar.adc import samples_to_cube
    from ..radar.cfar import OSCFARDetector
    from ..radar.config import RadarConfig
    from ..radar.rah import RAHBuilder

    sim = SequenceSimulator(make_scene(args.scene, args.seed), args.seed, params=SequenceParams(num_frames=1))
    frame = sim.radar_frame(0)
    config = RadarConfig.coloradar()
    builder = RAHBuilder(config)
    start = time.perf_counter()
    cube = samples_to_cube(frame.samples, config.waveform)
    rah = builder(cube)
    rah_ms = (time.perf_counter() - start) * 1e3
    points = OSCFARDetector(builder).detect(cube)
    args.out.mkdir(parents=True, exist_ok=True)
    np.save(args.out / "rah.npy", rah)
    np.save(args.out / "cfar_points.npy", points)
    png = save_rah_figure(
        args.out / "frontend.png", rah, builder.grid, points, title=f"simulated {args.scene}: RAH and OS-CFAR"
    )
    print(f"RAH {rah.shape} in {rah_ms:.1f} ms; OS-CFAR: {len(points)} points; figure: {png}")
    return 0


def image_array(msg) -> np.ndarray:
    return np.frombuffer(bytes(msg.data), dtype=np.float32).reshape(msg.height, msg.width)


def run(args: argparse.Namespace) -> int:
    if args.frontend_only:
        return frontend_only(args)
    from ..data.bev import BEVBuilder
    from ..data.scenes import make_scene
    from ..data.simulator import SequenceParams, SequenceSimulator
    from ..eval.figures import save_prediction_figure
    from ..eval.metrics import frame_metrics
    from ..radar.config import RadarConfig
    from ..ros.streaming import NodeProcess, StreamClient

    if args.frames < 1 or not args.rate > 0:
        raise CliError("--frames must be >= 1 and --rate positive")
    args.out.mkdir(parents=True, exist_ok=True)
    waveform = RadarConfig.coloradar().waveform
    print(f"simulating {args.frames} {args.scene} frames ...", flush=True)
    sim = SequenceSimulator(make_scene(args.scene, args.seed), args.seed, params=SequenceParams(num_frames=args.frames))
    frames = [sim.radar_frame(i).samples for i in range(args.frames)]
    last = args.frames - 1
    lidar_index = int(np.argmin(np.abs(sim.lidar_times_s - sim.radar_times_s[last])))
    lidar_points = sim.lidar_scan(lidar_index).points

    print("starting radar_diffusion_node ...", flush=True)
    node = NodeProcess({"publish_images": True}, log_path=args.out / "node.log")
    client = StreamClient(name="demo_client")
    try:
        client.wait_for_node(120, node)
        print(f"streaming at {args.rate:g} Hz ...", flush=True)
        stamps = client.stream(frames, waveform, args.rate)
        client.wait_for_clouds(len(frames), 10)
        time.sleep(1.2)
        diagnostics = client.latest_diagnostics() or {}
        clouds = list(client.collected.clouds)
        rah_images = list(client.collected.rah_images)
        bev_images = list(client.collected.bev_images)
    finally:
        client.close()
        status = node.stop()
    if not clouds:
        raise CliError(f"no clouds received (node exit status {status}); see {args.out / 'node.log'}")

    latencies = np.array([c.received_s - c.stamp_s for c in clouds]) * 1e3
    counts = np.array([len(c.points) for c in clouds])
    last_cloud = max(clouds, key=lambda c: c.stamp_s)
    grid_builder = BEVBuilder(lidar_to_radar=sim.rig.lidar_to_radar)
    _, lidar_radar = grid_builder(lidar_points)
    metrics = frame_metrics(last_cloud.points, lidar_radar) if abs(last_cloud.stamp_s - stamps[-1]) < 1e-6 else None
    summary = {
        "frames_sent": len(frames),
        "clouds_received": len(clouds),
        "points_per_cloud": {"mean": float(counts.mean()), "min": int(counts.min()), "max": int(counts.max())},
        "latency_ms": {
            "p50": float(np.percentile(latencies, 50)),
            "p95": float(np.percentile(latencies, 95)),
            "max": float(latencies.max()),
        },
        "node_status": {
            k: diagnostics.get(k)
            for k in (
                "level",
                "message",
                "Frames received",
                "Frames processed",
                "Frames dropped",
                "Frames rejected",
                "Inference latency p50 (ms)",
                "Rah latency p50 (ms)",
                "End-to-end latency p95 (ms)",
                "Execution provider",
            )
        },
    }
    if metrics is not None:
        summary["last_frame_vs_lidar"] = {
            "chamfer_m": metrics.chamfer_m,
            "hausdorff_m": metrics.hausdorff_m,
            "f_score": metrics.f_score,
        }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    rah = image_array(rah_images[-1]) if rah_images else np.zeros((128, 128), np.float32)
    bev = image_array(bev_images[-1]) if bev_images else None
    from ..grid import PolarGrid

    png = save_prediction_figure(
        args.out / "demo.png",
        PolarGrid(*rah.shape),
        rah,
        bev,
        last_cloud.points,
        reference_points=lidar_radar,
        title=f"simulated {args.scene}, last frame: RAH | predicted BEV | dense radar points vs LiDAR",
    )
    print(f"clouds received: {len(clouds)} of {len(frames)} frames")
    print(f"points per cloud: mean {counts.mean():.0f}, min {counts.min()}, max {counts.max()}")
    print(
        f"end-to-end latency (stamp -> cloud received): p50 {np.percentile(latencies, 50):.1f} ms, p95 {np.percentile(latencies, 95):.1f} ms"
    )
    if diagnostics:
        print(
            f"node diagnostics: {diagnostics.get('message')}; dropped {diagnostics.get('Frames dropped')}, rejected {diagnostics.get('Frames rejected')}, inference p50 {diagnostics.get('Inference latency p50 (ms)')} ms"
        )
    if metrics is not None:
        print(f"last frame vs simulated LiDAR: Chamfer {metrics.chamfer_m:.2f} m, F-score {metrics.f_score:.2f}")
    print(f"figure: {png}; summary: {args.out / 'summary.json'}")
    return 0 if len(clouds) == len(frames) else 1
