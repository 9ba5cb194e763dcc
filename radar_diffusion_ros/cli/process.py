"""``radar-diffusion process <bag> --out <bag>``: the pipeline on every radar frame of a bag, no ROS.

Reads ColoRadar ROS 1 bags or ROS 2 bags (rosbags), runs decode -> RAH -> consistency model ->
points on each ``dca1000_device/RadarCubeMsg`` and writes ``/radar/dense_points`` (and with
``--cfar`` ``/radar/cfar_points``) as sensor_msgs/PointCloud2 to a ROS 2 bag (mcap by default),
stamped like the input frames. ``--copy-topics`` copies other topics (LiDAR, TF, ...) through.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from ..model.providers import PROVIDERS_HELP
from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, help="input ROS 1 .bag or ROS 2 bag directory")
    parser.add_argument(
        "--out", type=Path, required=True, help="output ROS 2 bag directory (must not exist unless --overwrite)"
    )
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--model", type=Path, help="consistency model (default: the packaged one)")
    parser.add_argument("--radar-topic", default="/dca_node/data_cube")
    parser.add_argument("--output-topic", default="/radar/dense_points")
    parser.add_argument("--cfar", action="store_true", help="also write the OS-CFAR cloud on /radar/cfar_points")
    parser.add_argument(
        "--copy-topics", nargs="*", default=[], help="input topics to copy into the output bag unchanged"
    )
    parser.add_argument("--threshold", type=float, help="BEV probability threshold (default: the model's)")
    parser.add_argument("--num-steps", type=int, default=1)
    parser.add_argument("--num-samples", type=int, default=1)
    parser.add_argument("--history-frames", type=int, default=1, help="average predictions over N frames")
    parser.add_argument("--frame-id", default="", help="output frame id (default: the input's, or 'radar')")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--providers", nargs="+", default=["CPUExecutionProvider"], help=PROVIDERS_HELP)
    parser.add_argument("--antenna", type=Path, help="antenna_cfg.txt (default: packaged ColoRadar)")
    parser.add_argument("--coupling", type=Path, help="coupling_calib.txt (default: packaged ColoRadar when it fits)")
    parser.add_argument("--no-coupling", action="store_true")
    parser.add_argument("--quiet", action="store_true")


def cloud_message(typestore, points: np.ndarray, header):
    """A rosbags sensor_msgs/PointCloud2 laid out as create_cloud makes it."""
    types = typestore.types
    point_field = types["sensor_msgs/msg/PointField"]
    fields = [
        point_field(name=name, offset=4 * i, datatype=7, count=1) for i, name in enumerate(("x", "y", "z", "intensity"))
    ]
    points = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 4)
    return types["sensor_msgs/msg/PointCloud2"](
        header=header,
        height=1,
        width=points.shape[0],
        fields=fields,
        is_bigendian=sys.byteorder != "little",
        point_step=16,
        row_step=16 * points.shape[0],
        data=np.frombuffer(points.tobytes(), dtype=np.uint8),
        is_dense=True,
    )


def run(args: argparse.Namespace) -> int:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from tqdm import tqdm

    from .. import resources
    from ..data.rosmsgs import ros2_typestore
    from ..model.runner import ConsistencyRunner, ModelError
    from ..pipeline import PipelineSettings, PipelineSettingsError, RadarPipeline
    from ..radar.adc import RadarFrameError, check_message_dimensions
    from ..radar.config import AntennaLayout, CouplingCalibration, RadarConfig, RadarConfigError, Waveform
    from ..ros.bag_replay import BagReplayError, open_reader

    try:
        reader = open_reader(args.bag)
    except BagReplayError as exc:
        raise CliError(str(exc)) from None
    radar_connections = [c for c in reader.connections if c.topic == args.radar_topic]
    if not radar_connections:
        topics = sorted({c.topic for c in reader.connections})
        reader.close()
        raise CliError(f"{args.bag}: no {args.radar_topic} topic (the bag has {topics})")
    if args.out.exists():
        if not args.overwrite:
            raise CliError(f"{args.out} exists (use --overwrite)")
        shutil.rmtree(args.out) if args.out.is_dir() else args.out.unlink()

    try:
        runner = ConsistencyRunner(
            args.model or resources.DEFAULT_MODEL, threads=args.threads, providers=args.providers
        )
    except ModelError as exc:
        raise CliError(f"model: {exc}") from None
    for warning in runner.provider_warnings:
        print(f"warning: {warning}", file=sys.stderr)

    store = ros2_typestore()
    header_cls = store.types["std_msgs/msg/Header"]
    time_cls = store.types["builtin_interfaces/msg/Time"]
    pipeline = None
    processed = rejected = 0
    points_per_frame = []
    writer = Writer(
        args.out, version=9, storage_plugin=StoragePlugin.MCAP if args.storage == "mcap" else StoragePlugin.SQLITE3
    )
    writer.open()
    try:
        dense = writer.add_connection(args.output_topic, "sensor_msgs/msg/PointCloud2", typestore=store)
        cfar = (
            writer.add_connection("/radar/cfar_points", "sensor_msgs/msg/PointCloud2", typestore=store)
            if args.cfar
            else None
        )
        copies = {}
        for connection in reader.connections:
            if connection.topic in args.copy_topics and connection.topic not in copies:
                copies[connection.topic] = writer.add_connection(connection.topic, connection.msgtype, typestore=store)
        selected = radar_connections + [c for c in reader.connections if c.topic in copies]
        total = sum(c.msgcount for c in radar_connections)
        bar = tqdm(total=total, desc="process", unit="frame", disable=args.quiet)
        for connection, timestamp, raw in reader.messages(connections=selected):
            if connection.topic in copies:
                try:
                    message = reader.deserialize(raw, connection.msgtype)
                    writer.write(copies[connection.topic], timestamp, store.serialize_cdr(message, connection.msgtype))
                except Exception as exc:
                    print(
                        f"warning: skipping an undecodable {connection.msgtype} on {connection.topic}: {exc}",
                        file=sys.stderr,
                    )
                continue
            bar.update(1)
            try:
                msg = reader.deserialize(raw, connection.msgtype)
                if pipeline is None:
                    check_message_dimensions(msg)
                    waveform = Waveform.from_message(msg, source=f"{args.bag}:{args.radar_topic}")
                    antenna = (
                        AntennaLayout.from_coloradar_file(args.antenna)
                        if args.antenna
                        else AntennaLayout.coloradar_default()
                    )
                    coupling = None
                    if not args.no_coupling:
                        coupling = (
                            CouplingCalibration.from_coloradar_file(args.coupling)
                            if args.coupling
                            else CouplingCalibration.coloradar_default()
                        )
                        if (coupling.num_tx, coupling.num_rx, coupling.num_doppler_bins) != (
                            waveform.num_tx,
                            waveform.num_rx,
                            waveform.num_chirps_per_frame,
                        ):
                            coupling = None
                    pipeline = RadarPipeline(runner, RadarConfig(waveform, antenna, coupling))
                    settings = PipelineSettings(
                        threshold=runner.metadata.threshold if args.threshold is None else args.threshold,
                        num_steps=args.num_steps,
                        num_samples=args.num_samples,
                        history_frames=args.history_frames,
                    )
                    pipeline.update_settings(settings)
                output = pipeline.process_message(msg)
            except RadarFrameError as exc:
                rejected += 1
                print(f"warning: frame at {timestamp * 1e-9:.3f} s rejected: {exc}", file=sys.stderr)
                continue
            except (RadarConfigError, PipelineSettingsError) as exc:
                raise CliError(f"{args.bag}: {exc}") from None
            stamp = msg.header.stamp
            header = header_cls(
                stamp=time_cls(sec=int(stamp.sec), nanosec=int(stamp.nanosec)),
                frame_id=args.frame_id or msg.header.frame_id or "radar",
            )
            writer.write(
                dense,
                timestamp,
                store.serialize_cdr(cloud_message(store, output.points, header), "sensor_msgs/msg/PointCloud2"),
            )
            if cfar is not None:
                cloud = cloud_message(store, pipeline.cfar_points(output.cube), header)
                writer.write(cfar, timestamp, store.serialize_cdr(cloud, "sensor_msgs/msg/PointCloud2"))
            processed += 1
            points_per_frame.append(len(output.points))
        bar.close()
    finally:
        writer.close()
        reader.close()
    summary = {
        "input": str(args.bag),
        "output": str(args.out),
        "frames_processed": processed,
        "frames_rejected": rejected,
        "points_per_frame_mean": float(np.mean(points_per_frame)) if points_per_frame else 0.0,
        "model": str(runner.model_path),
    }
    print(json.dumps(summary, indent=2))
    return 0 if processed else 1
