"""``radar-diffusion benchmark-dca1000``: the capture rate the bridge keeps up with on loopback without loss.

The emulator streams random frames from a subprocess (its own interpreter, so it does not share
the GIL with the receiver) to the bridge's ROS-free core in this process: capture thread, frame
assembly, LVDS reorder and the ``array.array`` copy the node publishes. The frame rate steps up
until frames are lost or incomplete; the last clean step is the sustained rate.
"""

from __future__ import annotations

import argparse
import array
import multiprocessing
import tempfile
import time
from pathlib import Path

from . import CliError

COLORADAR_FRAME_BYTES = 3 * 4 * 128 * 128 * 4
COLORADAR_MBPS = COLORADAR_FRAME_BYTES * 10 / 1e6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cfg", default="coloradar", help="'coloradar' (3x4x128x128, 786,432-byte frames) or a .cfg")
    parser.add_argument("--rates", default="10,30,60,100,150,200,300,400", help="frame rates to try, comma separated")
    parser.add_argument("--seconds", type=float, default=2.0, help="streaming time per rate")
    parser.add_argument("--reorder-window", type=int, default=64)
    parser.add_argument("--socket-buffer", type=int, default=8 * 1024 * 1024, help="requested SO_RCVBUF (bytes)")
    parser.add_argument("--seed", type=int, default=0)


def _step(cfg_path: Path, rate: float, seconds: float, args) -> dict:
    from ..dca1000.emulator import stream_worker
    from ..dca1000.session import BridgeSettings, Dca1000Bridge

    delivered = {"frames": 0, "complete": 0}

    def consume(frame) -> None:
        samples = array.array("h")
        samples.frombytes(frame.samples.tobytes())
        delivered["frames"] += 1
        delivered["complete"] += frame.complete

    settings = BridgeSettings(
        radar_cfg=str(cfg_path),
        host_ip="127.0.0.1",
        fpga_ip="127.0.0.1",
        data_port=0,
        configure_dca=False,
        reorder_window=args.reorder_window,
        socket_buffer_bytes=args.socket_buffer,
        publish_incomplete=True,
        queue_frames=8,
    )
    bridge = Dca1000Bridge(settings, consume)
    frames = max(5, int(round(rate * seconds)))
    bridge.start()
    context = multiprocessing.get_context("spawn")
    result = context.Queue()
    sender = context.Process(
        target=stream_worker, args=(bridge.waveform, bridge.capture.port, rate, frames, args.seed, result), daemon=True
    )
    try:
        sender.start()
        report = result.get(timeout=frames / rate * 4 + 60)
        sender.join(timeout=10)
        deadline = time.monotonic() + 2.0
        while delivered["frames"] < frames and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        if sender.is_alive():
            sender.terminate()
        bridge.stop()
    stats = bridge.stats()
    elapsed = report["elapsed_s"]
    return {
        "rate": rate,
        "frames": frames,
        "sent_fps": frames / elapsed,
        "received_fps": delivered["complete"] / elapsed,
        "mbps": stats.bytes_received / elapsed / 1e6,
        "lost": stats.packets_lost + (report["packets_sent"] - stats.packets_received),
        "incomplete": frames - delivered["complete"],
        "queue_drops": bridge.counters.frames_dropped_queue,
        "buffer": bridge.capture.receive_buffer_bytes,
        "clean": delivered["complete"] == frames
        and stats.packets_lost == 0
        and bridge.counters.frames_dropped_queue == 0,
        "sender_limited": frames / elapsed < 0.95 * rate,
    }


def run(args: argparse.Namespace) -> int:
    from ..dca1000.lvds import frame_bytes
    from ..dca1000.radar_cli import coloradar_cfg_text
    from ..dca1000.session import load_radar_cfg
    from ..radar.config import RadarConfigError

    try:
        rates = [float(r) for r in args.rates.split(",") if r.strip()]
    except ValueError:
        raise CliError(f"--rates {args.rates!r}: expected numbers separated by commas") from None
    if not rates or min(rates) <= 0 or args.seconds <= 0:
        raise CliError("--rates and --seconds must be positive")
    if args.cfg == "coloradar":
        cfg_path = Path(tempfile.mkdtemp(prefix="benchmark_dca1000_")) / "coloradar_awr1843.cfg"
        cfg_path.write_text(coloradar_cfg_text())
    else:
        cfg_path = Path(args.cfg)
    try:
        waveform = load_radar_cfg(cfg_path, require_lvds=False)[1]
    except RadarConfigError as exc:
        raise CliError(str(exc)) from None
    size = frame_bytes(waveform)
    print(
        f"frames {' x '.join(map(str, waveform.cube_shape))} = {size:,} bytes; {args.seconds:g} s per rate on 127.0.0.1"
    )
    print(
        f"{'requested':>10} {'sent':>8} {'received':>9} {'MB/s':>8} {'lost pkts':>9} {'incomplete':>10} {'CPU ms/frame':>12}  result"
    )
    best = None
    for rate in rates:
        cpu_before = time.process_time()
        row = _step(cfg_path, rate, args.seconds, args)
        cpu_ms = (time.process_time() - cpu_before) * 1e3 / row["frames"]
        verdict = "clean" if row["clean"] else "LOSS"
        if row["sender_limited"]:
            verdict += " (sender could not keep the rate)"
        print(
            f"{rate:>10.1f} {row['sent_fps']:>8.1f} {row['received_fps']:>9.1f} {row['mbps']:>8.2f} {row['lost']:>9d} "
            f"{row['incomplete']:>10d} {cpu_ms:>12.2f}  {verdict}",
            flush=True,
        )
        if not row["clean"]:
            break
        best = row
        best["cpu_ms"] = cpu_ms
        if row["sender_limited"]:
            break
    print(f"socket receive buffer: {row['buffer']:,} bytes")
    if best is None:
        print("sustained: none of the rates was captured without loss")
        return 1
    mbps = best["received_fps"] * size / 1e6
    print(
        f"sustained: {best['received_fps']:.1f} frames/s = {mbps:.1f} MB/s without loss "
        f"({mbps / COLORADAR_MBPS:.1f}x the ColoRadar single-chip rate of {COLORADAR_MBPS:.2f} MB/s at 10 frames/s; "
        f"target >= 3x); receiver CPU {best['cpu_ms']:.2f} ms per frame"
    )
    return 0
