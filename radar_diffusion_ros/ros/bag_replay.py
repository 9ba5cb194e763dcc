"""bag_replay: play ColoRadar ROS 1 bags and ROS 2 bags (sqlite3, mcap) into ROS 2 with rosbags.

    bag_replay <bag> [--rate 1.0] [--start 0] [--duration 30] [--loop] [--remap /a:=/b]
               [--topics /dca_node/data_cube /os1_cloud_node/points ...] [--no-clock]

Messages go out at the recorded rate times ``--rate`` on their recorded topics (or remapped
ones), with reliable QoS (keep-last ``--qos-depth``) so that 786 KB radar frames arrive; /clock
carries the bag time for ``use_sim_time`` nodes. Types with no rclpy class here are skipped with
a warning; undecodable messages are counted and skipped.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .conversions import ConversionError, rclpy_class, to_rclpy
from .dds import apply_large_frame_profile

DEFAULT_TOPICS = (
    "/dca_node/data_cube",
    "/os1_cloud_node/points",
    "/lidar_ground_truth",
    "/tf",
    "/tf_static",
    "/gx5/imu/data",
)


class BagReplayError(RuntimeError):
    pass


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="bag_replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="ROS 1 .bag file or ROS 2 bag directory (sqlite3 or mcap)")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1.0)")
    parser.add_argument("--start", type=float, default=0.0, help="start offset into the bag (s)")
    parser.add_argument("--duration", type=float, default=math.inf, help="play this many bag seconds")
    parser.add_argument("--loop", action="store_true", help="play again from the start when done")
    parser.add_argument("--remap", action="append", default=[], metavar="FROM:=TO", help="topic remapping (repeatable)")
    parser.add_argument(
        "--topics", nargs="+", help=f"topics to play (default: all of {', '.join(DEFAULT_TOPICS)} present in the bag)"
    )
    parser.add_argument("--all-topics", action="store_true", help="play every topic whose type is known here")
    parser.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    parser.add_argument("--qos-depth", type=int, default=10, help="keep-last depth of the publishers (default 10)")
    parser.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=0.0,
        metavar="S",
        help="wait up to S seconds for a subscriber of the radar topic before playing",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error("--rate must be positive")
    if args.start < 0 or not args.duration > 0:
        parser.error("--start must be >= 0 and --duration > 0")
    remaps = {}
    for item in args.remap:
        if ":=" not in item:
            parser.error(f"--remap takes FROM:=TO, got {item!r}")
        source, target = item.split(":=", 1)
        remaps[source] = target
    args.remaps = remaps
    return args


def open_reader(path: Path):
    from rosbags.highlevel import AnyReader

    from ..data.rosmsgs import ros2_typestore

    if not path.exists():
        raise BagReplayError(f"{path}: no such bag")
    try:
        reader = AnyReader([path], default_typestore=ros2_typestore())
        reader.open()
    except Exception as exc:  # rosbags raises several reader error types
        raise BagReplayError(f"{path}: cannot open bag ({type(exc).__name__}: {exc})") from None
    return reader


class BagReplayNode(Node):
    def __init__(self, args: argparse.Namespace):
        super().__init__("bag_replay")
        self.args = args
        self.reader = open_reader(args.bag)
        present = {c.topic for c in self.reader.connections}
        wanted = set(args.topics) if args.topics else (present if args.all_topics else set(DEFAULT_TOPICS) & present)
        missing = sorted(set(args.topics or ()) - present)
        if missing:
            self.get_logger().warn(f"{args.bag}: topics not in the bag: {', '.join(missing)}")
        self.connections = []
        self.publishers_by_topic = {}
        self.classes = {}
        for connection in self.reader.connections:
            if connection.topic not in wanted:
                continue
            cls = rclpy_class(connection.msgtype)
            if cls is None:
                self.get_logger().warn(f"skipping {connection.topic}: no rclpy type {connection.msgtype} here")
                continue
            topic = args.remaps.get(connection.topic, connection.topic)
            if topic not in self.publishers_by_topic:
                durability = (
                    DurabilityPolicy.TRANSIENT_LOCAL if connection.topic == "/tf_static" else DurabilityPolicy.VOLATILE
                )
                qos = QoSProfile(
                    history=HistoryPolicy.KEEP_LAST,
                    depth=args.qos_depth,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=durability,
                )
                self.publishers_by_topic[topic] = self.create_publisher(cls, topic, qos)
            self.classes[connection.id] = (cls, topic)
            self.connections.append(connection)
        if not self.connections:
            raise BagReplayError(
                f"{args.bag}: none of the topics {sorted(wanted) or sorted(DEFAULT_TOPICS)} can be played (bag has {sorted(present)})"
            )
        self.clock_publisher = None
        if not args.no_clock:
            from rosgraph_msgs.msg import Clock

            self.clock_publisher = self.create_publisher(Clock, "/clock", 10)
        self.published = 0
        self.failed = 0
        self.radar_topic = args.remaps.get("/dca_node/data_cube", "/dca_node/data_cube")

    def wait_for_subscribers(self) -> None:
        if self.args.wait_for_subscribers <= 0 or self.radar_topic not in self.publishers_by_topic:
            return
        publisher = self.publishers_by_topic[self.radar_topic]
        deadline = time.monotonic() + self.args.wait_for_subscribers
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        if publisher.get_subscription_count() == 0:
            self.get_logger().warn(
                f"no subscriber on {self.radar_topic} after {self.args.wait_for_subscribers:g} s; playing anyway"
            )

    def publish_clock(self, bag_time_ns: int) -> None:
        if self.clock_publisher is None:
            return
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        self.clock_publisher.publish(
            Clock(clock=Time(sec=bag_time_ns // 1_000_000_000, nanosec=bag_time_ns % 1_000_000_000))
        )

    def play_once(self) -> None:
        args = self.args
        start_ns = self.reader.start_time + int(args.start * 1e9)
        stop_ns = self.reader.end_time if math.isinf(args.duration) else start_ns + int(args.duration * 1e9)
        total_s = max((min(stop_ns, self.reader.end_time) - start_ns) * 1e-9, 1e-9)
        wall_start = time.monotonic()
        last_progress = 0.0
        messages = self.reader.messages(connections=self.connections, start=start_ns, stop=stop_ns + 1)
        for connection, timestamp, raw in messages:
            if not rclpy.ok(context=self.context):
                return
            due = wall_start + (timestamp - start_ns) * 1e-9 / args.rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            cls, topic = self.classes[connection.id]
            try:
                message = self.reader.deserialize(raw, connection.msgtype)
                converted = to_rclpy(message, cls)
            except (ConversionError, Exception) as exc:  # a corrupt record must not stop the replay
                self.failed += 1
                self.get_logger().warn(
                    f"skipping an undecodable {connection.msgtype} on {connection.topic}: {exc}",
                    throttle_duration_sec=5.0,
                )
                continue
            self.publish_clock(timestamp)
            self.publishers_by_topic[topic].publish(converted)
            self.published += 1
            now = time.monotonic()
            if not args.quiet and now - last_progress >= 1.0:
                last_progress = now
                done = (timestamp - start_ns) * 1e-9
                print(
                    f"\rbag_replay: {done:7.1f} / {total_s:.1f} s ({100 * done / total_s:5.1f} %), {self.published} messages",
                    end="",
                    file=sys.stderr,
                    flush=True,
                )
        if not args.quiet:
            print(
                f"\rbag_replay: {total_s:7.1f} / {total_s:.1f} s (100.0 %), {self.published} messages, {self.failed} skipped",
                file=sys.stderr,
                flush=True,
            )

    def run(self) -> None:
        self.wait_for_subscribers()
        while True:
            self.play_once()
            if not self.args.loop or not rclpy.ok(context=self.context):
                break
        # Give reliable subscribers a moment to fetch the last samples before the node goes away.
        time.sleep(0.5)


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(``--ros-args ... [--]`` sections, everything else): our ``--remap a:=b`` must not reach rcl,
    which would take a bare ``a:=b`` for a (deprecated) remapping rule of this node."""
    ros, own = [], []
    inside = False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
            ros.append(arg)
        elif inside and arg == "--":
            inside = False
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return ros, own


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    ros_args, own_args = split_ros_args(argv[1:])
    try:
        apply_large_frame_profile()
    except FileNotFoundError as exc:
        print(f"bag_replay: error: {exc}", file=sys.stderr)
        return 1
    rclpy.init(args=[argv[0], *ros_args])
    try:
        args = parse_args(own_args)
        node = BagReplayNode(args)
    except BagReplayError as exc:
        print(f"bag_replay: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    except SystemExit as exc:
        rclpy.try_shutdown()
        return int(exc.code or 0)
    try:
        node.run()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.reader.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
