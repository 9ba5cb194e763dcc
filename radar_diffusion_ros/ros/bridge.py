"""``dca1000_bridge``: raw frames from an AWR1843 + DCA1000EVM to ``dca1000_device/RadarCubeMsg``.

A thin ROS adapter over :class:`radar_diffusion_ros.dca1000.session.Dca1000Bridge`: parameters
(declared with descriptors, validated on set), the RadarCubeMsg publisher (reliable keep-last 2 by
default: a 786 KB frame sent best-effort is lost entirely with default Fast DDS) and ``/diagnostics``.

Hardware: ``ros2 run radar_diffusion_ros dca1000_bridge --ros-args -p allow_remote:=true
-p radar_port:=/dev/ttyACM0 -p radar_cfg:=my.cfg`` (the DCA1000 addresses default to TI's
192.168.33.30 host / 192.168.33.180 FPGA; anything but loopback needs ``allow_remote``).
"""

from __future__ import annotations

import ipaddress
import sys
import time
from pathlib import Path

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

from .. import resources
from ..dca1000.lvds import IQ_ORDERS
from ..dca1000.session import BRIDGE_ERRORS, BridgeFrame, BridgeSettings, Dca1000Bridge
from . import diagnostics
from .dds import apply_large_frame_profile
from .messages import radar_cube_msg, seconds_to_stamp

NODE_NAME = "dca1000_bridge"
QOS_RELIABILITY = ("reliable", "best_effort")

_STRING, _BOOL, _INT, _DOUBLE = (
    ParameterType.PARAMETER_STRING,
    ParameterType.PARAMETER_BOOL,
    ParameterType.PARAMETER_INTEGER,
    ParameterType.PARAMETER_DOUBLE,
)

# name: (default, type, description, read_only, range)
PARAMETERS: dict[str, tuple] = {
    "radar_cfg": (
        str(resources.COLORADAR_TI_CFG),
        _STRING,
        "TI mmWave CLI .cfg of the radar (sent over its UART); default: the ColoRadar waveform the default model expects",
        True,
        None,
    ),
    "radar_port": (
        "",
        _STRING,
        "radar CLI serial port (e.g. /dev/ttyACM0); empty: the radar is configured elsewhere",
        True,
        None,
    ),
    "radar_baud": (115200, _INT, "radar CLI baud rate", True, (1200, 3000000)),
    "radar_timeout_s": (2.0, _DOUBLE, "seconds to wait for the radar's 'Done' per line", True, (0.1, 60.0)),
    "host_ip": ("192.168.33.30", _STRING, "this host's address on the DCA1000 network", True, None),
    "fpga_ip": ("192.168.33.180", _STRING, "the DCA1000 FPGA's address", True, None),
    "config_port": (4096, _INT, "host UDP port for DCA1000 configuration replies (0: any)", True, (0, 65535)),
    "fpga_config_port": (4096, _INT, "the DCA1000's UDP configuration port", True, (1, 65535)),
    "data_port": (4098, _INT, "host UDP port the DCA1000 streams ADC data to", True, (1, 65535)),
    "allow_remote": (False, _BOOL, "allow non-loopback addresses (true for real hardware)", True, None),
    "configure_dca": (
        True,
        _BOOL,
        "configure and start the DCA1000 (false: it is started elsewhere, only listen)",
        True,
        None,
    ),
    "iq_order": (
        "auto",
        _STRING,
        "LVDS IQ order: auto (adcbufCfg SampleSwap) | i_first (I0 I1 Q0 Q1) | q_first (Q0 Q1 I0 I1)",
        True,
        None,
    ),
    "frame_id": ("radar", _STRING, "header.frame_id of the published frames", False, None),
    "topic": ("/dca_node/data_cube", _STRING, "output topic (dca1000_device/RadarCubeMsg)", True, None),
    "publish_incomplete": (
        False,
        _BOOL,
        "publish frames with lost packets (zero-filled) instead of dropping them",
        False,
        None,
    ),
    "qos_reliability": ("reliable", _STRING, "output QoS reliability: reliable | best_effort", True, None),
    "qos_depth": (2, _INT, "output QoS keep-last depth", True, (1, 100)),
    "reorder_window": (64, _INT, "packets a frame waits for reordered packets before it is closed", True, (1, 4096)),
    "frame_timeout_s": (
        0.5,
        _DOUBLE,
        "seconds without packets after which an open frame is closed",
        True,
        (0.01, 10.0),
    ),
    "socket_buffer_bytes": (
        8 * 1024 * 1024,
        _INT,
        "requested SO_RCVBUF (capped by net.core.rmem_max)",
        True,
        (65536, 1 << 30),
    ),
    "packet_delay_us": (25.0, _DOUBLE, "DCA1000 inter-packet delay", True, (0.0, 524.0)),
    "command_timeout_s": (1.0, _DOUBLE, "seconds to wait for a DCA1000 reply", True, (0.05, 30.0)),
    "command_retries": (3, _INT, "tries per DCA1000 command", True, (1, 20)),
    "diagnostics_period_s": (1.0, _DOUBLE, "seconds between /diagnostics updates", True, (0.1, 60.0)),
}


def _descriptor(name: str) -> ParameterDescriptor:
    default, kind, description, read_only, bounds = PARAMETERS[name]
    descriptor = ParameterDescriptor(name=name, type=kind, description=description, read_only=read_only)
    if bounds is not None and kind == _INT:
        descriptor.integer_range = [IntegerRange(from_value=bounds[0], to_value=bounds[1], step=1)]
    elif bounds is not None and kind == _DOUBLE:
        descriptor.floating_point_range = [FloatingPointRange(from_value=bounds[0], to_value=bounds[1], step=0.0)]
    return descriptor


def validate_parameter(name: str, value) -> str | None:
    """The reason ``value`` is unusable for parameter ``name``, or None."""
    if name not in PARAMETERS:
        return None
    _, kind, _, _, bounds = PARAMETERS[name]
    if bounds is not None and not bounds[0] <= value <= bounds[1]:
        return f"{name} = {value} is outside {bounds[0]}..{bounds[1]}"
    if name == "radar_cfg" and not Path(value).is_file():
        return f"radar_cfg: no such file: {value}"
    if name in ("host_ip", "fpga_ip"):
        try:
            ipaddress.IPv4Address(value)
        except ValueError:
            return f"{name}: {value!r} is not an IPv4 address"
    if name == "iq_order" and value not in IQ_ORDERS:
        return f"iq_order: {value!r} is not one of {', '.join(IQ_ORDERS)}"
    if name == "qos_reliability" and value not in QOS_RELIABILITY:
        return f"qos_reliability: {value!r} is not one of {', '.join(QOS_RELIABILITY)}"
    if name in ("frame_id", "topic") and not str(value).strip():
        return f"{name} must not be empty"
    return None


class Dca1000BridgeNode(Node):
    """Publishes one RadarCubeMsg per frame captured from the DCA1000, and capture diagnostics."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self._stopped = False
        try:
            self._setup()
        except BaseException:
            self._stopped = True
            super().destroy_node()
            raise

    def _setup(self) -> None:
        self.add_on_set_parameters_callback(self._on_set_parameters)
        for name, (default, *_rest) in PARAMETERS.items():
            self.declare_parameter(name, default, _descriptor(name))
        self.add_post_set_parameters_callback(self._after_set_parameters)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.frame_id = p["frame_id"]
        settings = BridgeSettings(
            radar_cfg=p["radar_cfg"],
            radar_port=p["radar_port"],
            radar_baud=p["radar_baud"],
            radar_timeout_s=p["radar_timeout_s"],
            host_ip=p["host_ip"],
            fpga_ip=p["fpga_ip"],
            config_port=p["config_port"],
            fpga_config_port=p["fpga_config_port"],
            data_port=p["data_port"],
            configure_dca=p["configure_dca"],
            iq_order=p["iq_order"],
            reorder_window=p["reorder_window"],
            frame_timeout_s=p["frame_timeout_s"],
            socket_buffer_bytes=p["socket_buffer_bytes"],
            packet_delay_us=p["packet_delay_us"],
            command_timeout_s=p["command_timeout_s"],
            command_retries=p["command_retries"],
            allow_remote=p["allow_remote"],
            publish_incomplete=p["publish_incomplete"],
        )
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=p["qos_depth"],
            reliability=ReliabilityPolicy.RELIABLE
            if p["qos_reliability"] == "reliable"
            else ReliabilityPolicy.BEST_EFFORT,
        )
        from dca1000_device.msg import RadarCubeMsg

        self.publisher = self.create_publisher(RadarCubeMsg, p["topic"], qos)
        self.bridge = Dca1000Bridge(settings, self._publish, log=self.get_logger().info)
        self.waveform = self.bridge.waveform
        self.diagnostics = diagnostics.DiagnosticsPublisher(self, f"DCA1000EVM {p['fpga_ip']}")
        self._period_s = p["diagnostics_period_s"]
        self._last = (time.monotonic(), self.bridge.stats(), 0)
        self._published = 0
        self._started_s = time.time()
        self._last_queue_drops = 0
        self.bridge.start()
        if self.bridge.capture.receive_buffer_bytes < settings.socket_buffer_bytes // 2:
            self.get_logger().warn(
                f"socket receive buffer is {self.bridge.capture.receive_buffer_bytes} bytes, {settings.socket_buffer_bytes} "
                "requested: raise net.core.rmem_max (sysctl) to avoid packet loss at high frame rates"
            )
        self.timer = self.create_timer(self._period_s, self._update_diagnostics)

    # Parameters -------------------------------------------------------------------------------
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for parameter in parameters:
            reason = validate_parameter(parameter.name, parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters) -> None:
        for parameter in parameters:
            if parameter.name == "publish_incomplete":
                self.bridge.publish_incomplete = bool(parameter.value)
            elif parameter.name == "frame_id":
                self.frame_id = parameter.value

    # Frames -------------------------------------------------------------------------------------
    def _publish(self, frame: BridgeFrame) -> None:
        if self._stopped or not self.context.ok():
            return  # shutting down: the frames flushed by the capture have nowhere to go
        header = Header(stamp=seconds_to_stamp(frame.stamp_s), frame_id=self.frame_id)
        self.publisher.publish(radar_cube_msg(frame.samples, self.waveform, header))
        self._published += 1

    # Diagnostics --------------------------------------------------------------------------------
    def _update_diagnostics(self) -> None:
        now = time.monotonic()
        stats = self.bridge.stats()
        counters = self.bridge.counters
        dca_errors = self.bridge.poll_dca_errors()
        last_time, last, last_published = self._last
        self._last = (now, stats, self._published)
        dt = max(now - last_time, 1e-6)
        rate = (self._published - last_published) / dt
        captured_rate = (
            stats.frames_complete + stats.frames_incomplete - last.frames_complete - last.frames_incomplete
        ) / dt
        expected = 1.0 / self.waveform.frame_period_s if self.waveform.frame_period_s else None
        last_packet = self.bridge.capture.last_packet_s
        silence_s = time.time() - last_packet if last_packet is not None else None
        values = {
            "Actual frequency (Hz)": rate,
            "Expected frequency (Hz)": expected if expected is not None else "unknown",
            "Captured frames per second": captured_rate,
            "Capture rate (MB/s)": (stats.bytes_received - last.bytes_received) / dt / 1e6,
            "Published frames": self._published,
            "Packets received": stats.packets_received,
            "Packets lost": stats.packets_lost,
            "Packets out of order": stats.packets_out_of_order,
            "Packets duplicated": stats.packets_duplicated,
            "Packets late": stats.packets_late,
            "Malformed packets": stats.packets_malformed,
            "Packets from other senders": stats.packets_foreign,
            "Complete frames": stats.frames_complete,
            "Incomplete frames": stats.frames_incomplete,
            "Incomplete frames dropped": counters.frames_dropped_incomplete,
            "Frames missed": stats.frames_missed,
            "Frames dropped (publisher behind)": counters.frames_dropped_queue,
            "Capture restarts": stats.restarts,
            "Stream discontinuities": stats.discontinuities,
            "Socket errors": stats.socket_errors,
            "Socket receive buffer (bytes)": self.bridge.capture.receive_buffer_bytes,
            "Seconds since last packet": silence_s if silence_s is not None else "never",
            "DCA1000 FPGA version": ".".join(map(str, self.bridge.fpga_version))
            if self.bridge.fpga_version
            else "not read",
            "DCA1000 system errors": len(self.bridge.dca_errors),
        }
        timeout_s = max(2.0, 3 * (self.waveform.frame_period_s or 0.1))
        lost = stats.packets_lost - last.packets_lost
        incomplete = stats.frames_incomplete - last.frames_incomplete
        queue_drops = counters.frames_dropped_queue - self._last_queue_drops
        self._last_queue_drops = counters.frames_dropped_queue
        if stats.socket_errors > last.socket_errors:
            level, message = diagnostics.ERROR, f"socket errors: {self.bridge.capture.error}"
        elif last_packet is None:
            level = diagnostics.STALE if time.time() - self._started_s < timeout_s else diagnostics.ERROR
            message = "no data from the DCA1000 yet"
        elif silence_s > timeout_s:
            level, message = diagnostics.ERROR, f"no data for {silence_s:.1f} s"
        elif lost or incomplete or dca_errors or queue_drops:
            level = diagnostics.WARN
            message = f"{lost} packets lost, {incomplete} incomplete frames in the last {dt:.1f} s"
            if queue_drops:
                message += f"; {queue_drops} frames dropped because publishing fell behind"
            if dca_errors:
                message += f"; DCA1000 SYSTEM_ERROR statuses {dca_errors}"
        elif expected is not None and rate < 0.8 * expected:
            level, message = diagnostics.WARN, f"publishing {rate:.1f} Hz, expected {expected:.1f} Hz"
        else:
            level, message = diagnostics.OK, f"{rate:.1f} frames/s"
        self.diagnostics.publish([self.diagnostics.status("capture", level, message, values)])

    def destroy_node(self) -> None:
        if not self._stopped:
            self._stopped = True
            if hasattr(self, "bridge"):
                self.bridge.stop()
        super().destroy_node()


def main(args=None) -> int:
    try:
        apply_large_frame_profile()
    except FileNotFoundError as exc:
        print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
        return 1
    rclpy.init(args=args)
    node = None
    try:
        node = Dca1000BridgeNode()
    except (*BRIDGE_ERRORS, rclpy.exceptions.ParameterException) as exc:
        print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
