"""``radar-diffusion soak``: many frames through the running node at its maximum rate.

Starts radar_diffusion_node as a subprocess, then sends simulated frames closed-loop (the next
frame as soon as the previous cloud arrives, so the node runs flat out), with an optional
malformed frame every N frames. Reports throughput, latency, the node's memory growth after the
warm-up (target <= 20 MB) and whether it crashed; writes a PNG of RSS over frames.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=10_000, help="valid frames to push through (default 10000)")
    parser.add_argument("--warmup", type=int, default=200, help="frames before the memory baseline (default 200)")
    parser.add_argument(
        "--bad-every", type=int, default=500, help="also send a malformed frame every N frames (0: never)"
    )
    parser.add_argument(
        "--timeout", type=float, default=10.0, help="seconds to wait for a cloud before counting a loss"
    )
    parser.add_argument("--model", type=Path, help="model (default: the packaged one)")
    parser.add_argument("--out", type=Path, default=Path("out/soak"))
    parser.add_argument("--seed", type=int, default=3)


def simulated_frames(count: int, seed: int) -> list[np.ndarray]:
    from ..data.scenes import SCENE_KINDS, make_scene
    from ..data.simulator import SequenceParams, SequenceSimulator

    frames = []
    per_scene = max(1, count // len(SCENE_KINDS))
    for k, kind in enumerate(SCENE_KINDS):
        sim = SequenceSimulator(make_scene(kind, seed + k), seed + k, params=SequenceParams(num_frames=per_scene))
        frames += [sim.radar_frame(i).samples for i in range(per_scene)]
    return frames


def run(args: argparse.Namespace) -> int:
    import psutil
    from std_msgs.msg import Header

    from ..radar.config import RadarConfig
    from ..ros.messages import radar_cube_msg, seconds_to_stamp
    from ..ros.streaming import NodeProcess, StreamClient

    if args.frames < 1 or args.warmup < 0:
        raise CliError("--frames must be >= 1 and --warmup >= 0")
    args.out.mkdir(parents=True, exist_ok=True)
    waveform = RadarConfig.coloradar().waveform
    print("simulating frames ...", flush=True)
    frames = simulated_frames(20, args.seed)
    parameters = {"model_path": str(args.model)} if args.model else {}
    node = NodeProcess(parameters, log_path=args.out / "node.log")
    client = StreamClient(name="soak_client")
    rss_mb, rss_at = [], []
    lost = bad_sent = 0
    latencies = []
    started = None
    try:
        client.wait_for_node(120, node)
        process = psutil.Process(node.pid())
        baseline = None
        started = time.monotonic()
        for i in range(args.warmup + args.frames):
            if not node.alive():
                break
            if args.bad_every and i and i % args.bad_every == 0:
                bad = radar_cube_msg(
                    frames[0][:1000], waveform, Header(stamp=seconds_to_stamp(time.time()), frame_id="radar")
                )
                client.publish_message(bad)
                bad_sent += 1
            expected = client.clouds_received + 1
            stamp = client.publish(frames[i % len(frames)], waveform)
            if client.wait_for_total_clouds(expected, args.timeout):
                latencies.append(client.collected.clouds[-1].received_s - stamp)
            else:
                lost += 1
            with client._lock:  # keep memory of the collector flat
                del client.collected.clouds[:-1]
                del client.collected.diagnostics[:-2]
            if i == args.warmup:
                baseline = process.memory_info().rss
            if i % 100 == 0:
                rss_mb.append(process.memory_info().rss / 2**20)
                rss_at.append(i)
                if i % 1000 == 0:
                    print(f"{i} frames, node RSS {rss_mb[-1]:.1f} MB, {lost} lost", flush=True)
        elapsed = time.monotonic() - started
        alive = node.alive()
        final_rss = process.memory_info().rss if alive else None
        # /diagnostics comes at 1 Hz: wait for a status that has seen every frame sent.
        deadline = time.monotonic() + 5.0
        diagnostics = client.latest_diagnostics() or {}
        while alive and time.monotonic() < deadline:
            seen = int(diagnostics.get("Frames processed", 0)) + int(diagnostics.get("Frames rejected", 0))
            if seen >= args.warmup + args.frames - lost + bad_sent:
                break
            time.sleep(0.2)
            diagnostics = client.latest_diagnostics() or {}
    finally:
        client.close()
        status = node.stop()
    processed = args.warmup + args.frames - lost
    growth = None if final_rss is None or baseline is None else (final_rss - baseline) / 2**20
    report = {
        "frames_sent": args.warmup + args.frames,
        "malformed_frames_sent": bad_sent,
        "clouds_received": processed,
        "frames_lost": lost,
        "crashed": not alive,
        "node_exit_status": status,
        "elapsed_s": elapsed,
        "throughput_hz": processed / elapsed if elapsed else 0.0,
        "latency_p50_ms": float(np.percentile(latencies, 50) * 1e3) if latencies else None,
        "latency_p95_ms": float(np.percentile(latencies, 95) * 1e3) if latencies else None,
        "memory_growth_mb_after_warmup": growth,
        "memory_target_mb": 20.0,
        "node_frames_rejected": diagnostics.get("Frames rejected"),
        "node_frames_processed": diagnostics.get("Frames processed"),
    }
    (args.out / "soak.json").write_text(json.dumps(report, indent=2))
    try:
        from ..plotting import pyplot, save_png

        plt = pyplot()
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(rss_at, rss_mb)
        ax.axvline(args.warmup, color="0.6", linestyle="--", label="memory baseline")
        ax.set_xlabel("frame")
        ax.set_ylabel("node RSS (MB)")
        ax.set_title("radar_diffusion_node memory during the soak")
        ax.legend()
        fig.tight_layout()
        save_png(fig, args.out / "soak_rss.png")
    except ImportError:
        pass
    print(json.dumps(report, indent=2))
    ok = alive and lost == 0 and growth is not None and growth <= 20.0
    print("soak: PASS" if ok else "soak: FAIL (crash, lost frames or memory growth above 20 MB)")
    return 0 if ok else 1
