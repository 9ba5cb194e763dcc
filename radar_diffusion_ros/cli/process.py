"""``radar-diffusion process <bag> --out <bag>``: the pipeline on every radar frame of a bag, no ROS.

Reads ColoRadar ROS 1 bags or ROS 2 bags (rosbags; a truncated bag is salvaged as ``prepare``
does: one warning, the readable part processed), runs decode -> RAH -> consistency model ->
points on each ``dca1000_device/RadarCubeMsg`` and writes the node's outputs under the names they
have in the root namespace: ``/radar/dense_points`` (sensor_msgs/PointCloud2), ``/radar/scan``
(sensor_msgs/LaserScan, unless ``--no-scan``) and with ``--cfar`` ``/radar/cfar_points``, to a ROS 2
bag (mcap by default), stamped like the input frames. ``--copy-topics`` copies other topics (LiDAR,
TF, ...) through. Options are checked before anything is written; a run that fails part-way
removes its incomplete output. The workflow is :func:`radar_diffusion_ros.bag_processing.process_bag`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..model.providers import PROVIDERS_HELP
from ..subcell import DEFAULT_POINT_PLACEMENT, POINT_PLACEMENTS
from ..topics import INPUT_TOPIC, OUTPUT_TOPICS, in_root_namespace
from . import CliError
from .options import add_array_orientation, add_coupling, add_threads, coupling_choice, settings_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, help="input ROS 1 .bag or ROS 2 bag directory")
    parser.add_argument(
        "--out", type=Path, required=True, help="output ROS 2 bag directory (must not exist unless --overwrite)"
    )
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--model", type=Path, help="consistency model (default: the packaged one)")
    parser.add_argument("--radar-topic", default=in_root_namespace(INPUT_TOPIC))
    cloud, scan, cfar = (in_root_namespace(OUTPUT_TOPICS[k]) for k in ("cloud", "scan", "cfar"))
    parser.add_argument(
        "--output-topic", default=cloud, help=f"topic of the dense clouds (default {cloud}, the node's)"
    )
    parser.add_argument("--scan-topic", default=scan, help=f"topic of the LaserScans (default {scan}, the node's)")
    parser.add_argument("--no-scan", action="store_true", help="do not write the LaserScans")
    parser.add_argument("--cfar", action="store_true", help="also write the OS-CFAR cloud (on --cfar-topic)")
    parser.add_argument("--cfar-topic", default=cfar, help=f"default {cfar}, the node's")
    parser.add_argument(
        "--copy-topics", nargs="*", default=[], help="input topics to copy into the output bag unchanged"
    )
    parser.add_argument("--threshold", type=float, help="BEV probability threshold (default: the model's)")
    parser.add_argument(
        "--peak-threshold",
        type=float,
        help="faint local maxima above it are points too; 0: off (default: the model's)",
    )
    parser.add_argument("--num-steps", type=int, default=1)
    parser.add_argument("--num-samples", type=int, default=1)
    parser.add_argument("--history-frames", type=int, default=1, help="average predictions over N frames")
    parser.add_argument(
        "--point-placement",
        choices=POINT_PLACEMENTS,
        default=DEFAULT_POINT_PLACEMENT,
        help=f"where a cell's point sits: centre or subcell (default {DEFAULT_POINT_PLACEMENT}, as the node)",
    )
    parser.add_argument("--frame-id", default="", help="output frame id (default: the input's, or 'radar')")
    add_threads(parser, default=2)
    parser.add_argument("--providers", nargs="+", default=["CPUExecutionProvider"], help=PROVIDERS_HELP)
    parser.add_argument("--antenna", type=Path, help="antenna_cfg.txt (default: packaged ColoRadar)")
    add_coupling(parser)
    add_array_orientation(parser, what="the recording's radar")
    parser.add_argument("--quiet", action="store_true")


def run(args: argparse.Namespace) -> int:
    from ..bag_processing import ProcessError, ProcessSettings, process_bag

    settings = settings_from_args(ProcessSettings, args, coupling=coupling_choice(args))
    try:
        summary = process_bag(settings, progress=not args.quiet)
    except ProcessError as exc:
        raise CliError(str(exc)) from None
    print(json.dumps(summary, indent=2))
    return 0 if summary["frames_processed"] else 1
