"""radar_diffusion_node: live RadarCubeMsg frames -> dense PointCloud2 on /radar/dense_points.

The subscription callback validates and decodes the frame (under a millisecond; malformed frames
are rejected there, so they never displace a valid one) and hands the newest cube to a worker
thread (latest-frame policy: a frame still waiting when the next one arrives is dropped and
counted), so callbacks never block on inference and nothing queues without bound. The worker
builds the RAH, runs the consistency model with onnxruntime, converts the BEV to points and
publishes.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import Header

from .. import resources
from ..monitor import STALE, StreamMonitor
from ..pipeline import STAGES, PipelineSettings, PipelineSettingsError, RadarPipeline
from ..radar.adc import RadarFrameError
from ..radar.config import AntennaLayout, CouplingCalibration, RadarConfig, RadarConfigError, Waveform
from ..radar.rah import RAHParamsError
from .dds import apply_large_frame_profile
from .diagnostics import DiagnosticsPublisher
from .messages import image_32fc1, points_to_cloud, stamp_to_seconds

NODE_NAME = "radar_diffusion_node"
DIAGNOSTIC_TASK = "Radar diffusion pipeline"
DYNAMIC = ("threshold", "num_steps", "num_samples", "max_range_m", "history_frames", "publish_cfar", "publish_images")


class NodeStartupError(RuntimeError):
    """The node cannot start (model, configuration, QoS); the message is one line for the user."""


def qos_profile(reliability: str, depth: int, durability: str = "volatile") -> QoSProfile:
    reliabilities = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
    durabilities = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
    if reliability not in reliabilities:
        raise ValueError(f"qos_reliability must be one of {sorted(reliabilities)}, got {reliability!r}")
    if durability not in durabilities:
        raise ValueError(f"qos_durability must be one of {sorted(durabilities)}, got {durability!r}")
    if not 1 <= depth <= 100:
        raise ValueError(f"qos_depth must be in [1, 100], got {depth}")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=reliabilities[reliability],
        durability=durabilities[durability],
    )


def _descriptor(
    description: str, read_only: bool = False, floating=None, integer=None, kind=None
) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if floating is not None:
        descriptor.floating_point_range = [FloatingPointRange(from_value=floating[0], to_value=floating[1], step=0.0)]
    if integer is not None:
        descriptor.integer_range = [IntegerRange(from_value=integer[0], to_value=integer[1], step=1)]
    if kind is not None:
        descriptor.type = kind
    return descriptor


class RadarDiffusionNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._declare_static_parameters()
        p = self._static
        try:
            self.config = self._load_radar_config()
            from ..model.runner import ConsistencyRunner, ModelError
        except (RadarConfigError, ImportError) as exc:
            raise NodeStartupError(str(exc)) from None
        try:
            self.runner = ConsistencyRunner(
                p["model_path"] or resources.DEFAULT_MODEL,
                providers=tuple(p["execution_providers"]),
                threads=p["threads"],
                seed=p["seed"],
                warmup=True,
                spin_wait=p["spin_wait"],
            )
            self.pipeline = RadarPipeline(self.runner, self.config)
        except ModelError as exc:
            raise NodeStartupError(f"model: {exc}") from None
        except (RAHParamsError, RadarConfigError, PipelineSettingsError) as exc:
            raise NodeStartupError(
                f"model {self.runner.model_path} does not fit the radar configuration: {exc}"
            ) from None
        self.grid = self.pipeline.grid
        self._declare_dynamic_parameters()
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        try:
            input_qos = qos_profile(p["qos_reliability"], p["qos_depth"], p["qos_durability"])
        except ValueError as exc:
            raise NodeStartupError(str(exc)) from None
        from dca1000_device.msg import RadarCubeMsg

        output_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE)
        self.cloud_publisher = self.create_publisher(PointCloud2, p["output_topic"], output_qos)
        self.cfar_publisher = self.create_publisher(PointCloud2, p["cfar_topic"], output_qos)
        self.rah_publisher = self.create_publisher(Image, p["rah_image_topic"], output_qos)
        self.bev_publisher = self.create_publisher(Image, p["bev_image_topic"], output_qos)
        self.diagnostics = DiagnosticsPublisher(self, hardware_id=p["input_topic"])
        self.monitor = StreamMonitor(("transport", "handoff") + STAGES + ("publish",))
        self.monitor.policy.stale_after_s = p["stale_timeout_s"]
        self._slot = None
        self._slot_lock = threading.Condition()
        self._stopping = False
        self.subscription = self.create_subscription(RadarCubeMsg, p["input_topic"], self._on_frame, input_qos)
        self.diagnostics_timer = self.create_timer(1.0 / p["diagnostics_rate_hz"], self._publish_diagnostics)
        self.worker = threading.Thread(target=self._work, name="radar_diffusion_worker", daemon=True)
        self.worker.start()
        meta = self.runner.metadata
        for warning in self.runner.provider_warnings:
            self.get_logger().warning(f"execution_providers: {warning}")
        self.get_logger().info(
            f"model {self.runner.model_path.name} ({meta.kind}, preset {meta.preset}, history {meta.history_frames}, "
            f"sha256 {self.runner.model_sha256[:12]}) on {self.runner.provider_spec}; grid {self.grid.shape} to "
            f"{self.grid.max_range_m:g} m; subscribed to {p['input_topic']} ({p['qos_reliability']}, depth {p['qos_depth']}); "
            f"publishing {p['output_topic']}"
        )

    # Parameters -------------------------------------------------------------------------------
    def _declare_static_parameters(self) -> None:
        ro = True
        string_array = ParameterType.PARAMETER_STRING_ARRAY
        specs = [
            (
                "input_topic",
                "/dca_node/data_cube",
                _descriptor("RadarCubeMsg input topic (ColoRadar: /dca_node/data_cube)", ro),
            ),
            ("output_topic", "/radar/dense_points", _descriptor("dense PointCloud2 output topic", ro)),
            ("cfar_topic", "/radar/cfar_points", _descriptor("OS-CFAR PointCloud2 topic (when publish_cfar)", ro)),
            ("rah_image_topic", "/radar/rah_image", _descriptor("RAH as 32FC1 Image (when publish_images)", ro)),
            (
                "bev_image_topic",
                "/radar/bev_image",
                _descriptor("predicted BEV probability as 32FC1 Image (when publish_images)", ro),
            ),
            (
                "frame_id",
                "",
                _descriptor("frame id of the outputs; empty: the input frame's (or 'radar' if it has none)", ro),
            ),
            (
                "qos_reliability",
                "reliable",
                _descriptor(
                    "input QoS reliability: reliable | best_effort (see README before choosing best_effort)", ro
                ),
            ),
            ("qos_depth", 2, _descriptor("input QoS keep-last depth", ro, integer=(1, 100))),
            ("qos_durability", "volatile", _descriptor("input QoS durability: volatile | transient_local", ro)),
            ("model_path", "", _descriptor("ONNX consistency model; empty: the packaged default model", ro)),
            (
                "execution_providers",
                ["CPUExecutionProvider"],
                _descriptor(
                    "onnxruntime execution providers in order of preference, each NAME[:KEY=VALUE,...], e.g. "
                    "[OpenVINOExecutionProvider:precision=bf16, CPUExecutionProvider]; unavailable ones are skipped with a warning",
                    ro,
                    kind=string_array,
                ),
            ),
            (
                "threads",
                1,
                _descriptor(
                    "onnxruntime intra-op threads (1 keeps a core of a 2-core computer free for DDS and the RAH)",
                    ro,
                    integer=(1, 64),
                ),
            ),
            (
                "spin_wait",
                False,
                _descriptor(
                    "onnxruntime worker threads spin between operators instead of sleeping (faster on an otherwise idle machine with spare cores)",
                    ro,
                ),
            ),
            ("seed", 0, _descriptor("seed of the diffusion noise", ro, integer=(0, 2**31 - 1))),
            (
                "waveform_cfg",
                "",
                _descriptor(
                    "expected waveform: ColoRadar waveform_cfg.txt or TI .cfg; empty: packaged ColoRadar; frames that differ are rejected",
                    ro,
                ),
            ),
            ("antenna_cfg", "", _descriptor("antenna_cfg.txt; empty: packaged ColoRadar AWR1843BOOST layout", ro)),
            (
                "coupling_calib",
                "",
                _descriptor(
                    "coupling_calib.txt; empty: packaged ColoRadar calibration when it fits the waveform; 'none': no coupling removal",
                    ro,
                ),
            ),
            ("diagnostics_rate_hz", 1.0, _descriptor("/diagnostics publication rate", ro, floating=(0.1, 10.0))),
            (
                "stale_timeout_s",
                3.0,
                _descriptor("diagnostics turn STALE after this long without input", ro, floating=(0.1, 3600.0)),
            ),
        ]
        self._static = {}
        for name, default, descriptor in specs:
            self.declare_parameter(name, default, descriptor)
            self._static[name] = self.get_parameter(name).value

    def _declare_dynamic_parameters(self) -> None:
        meta = self.runner.metadata
        specs = [
            (
                "threshold",
                float(meta.threshold),
                _descriptor("BEV probability above which a pixel becomes a point", floating=(0.0, 0.999)),
            ),
            (
                "num_steps",
                1,
                _descriptor(
                    "consistency sampling steps (1 = one-step; more re-noise on the Karras schedule)", integer=(1, 40)
                ),
            ),
            (
                "num_samples",
                1,
                _descriptor(
                    "noise samples per frame in one batch; >1 gives per-point agreement as intensity", integer=(1, 16)
                ),
            ),
            (
                "max_range_m",
                float(self.grid.max_range_m),
                _descriptor("points beyond this range are not published", floating=(0.1, float(self.grid.max_range_m))),
            ),
            ("history_frames", 1, _descriptor("average the predicted BEV over the last N frames", integer=(1, 30))),
            ("publish_cfar", False, _descriptor("also publish the OS-CFAR baseline cloud")),
            ("publish_images", False, _descriptor("also publish the RAH and predicted BEV as 32FC1 images")),
        ]
        for name, default, descriptor in specs:
            self.declare_parameter(name, default, descriptor)
        self._dynamic = {name: self.get_parameter(name).value for name in DYNAMIC}
        try:
            self.pipeline.update_settings(self._settings_from(self._dynamic))
        except PipelineSettingsError as exc:
            raise NodeStartupError(f"parameter: {exc}") from None

    def _settings_from(self, values: dict) -> PipelineSettings:
        return replace(
            self.pipeline.settings,
            threshold=float(values["threshold"]),
            num_steps=int(values["num_steps"]),
            num_samples=int(values["num_samples"]),
            max_range_m=float(values["max_range_m"]),
            history_frames=int(values["history_frames"]),
        )

    def _validate_parameters(self, parameters) -> SetParametersResult:
        values = dict(self._dynamic)
        for parameter in parameters:
            if parameter.name not in DYNAMIC:
                continue  # read-only ones are refused by rclpy with its own reason
            values[parameter.name] = parameter.value
            expected = type(self._dynamic[parameter.name])
            if expected is float and isinstance(parameter.value, int) and not isinstance(parameter.value, bool):
                values[parameter.name] = float(parameter.value)
            elif not isinstance(values[parameter.name], expected):
                return SetParametersResult(
                    successful=False, reason=f"{parameter.name} must be a {expected.__name__}, got {parameter.value!r}"
                )
            if expected is float and not math.isfinite(values[parameter.name]):
                return SetParametersResult(successful=False, reason=f"{parameter.name} must be finite")
        try:
            self._settings_from(values).validate(self.grid)
        except PipelineSettingsError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if values["max_range_m"] > self.grid.max_range_m:
            return SetParametersResult(
                successful=False, reason=f"max_range_m must be at most the model grid's {self.grid.max_range_m:g} m"
            )
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        changed = [p for p in parameters if p.name in DYNAMIC]
        if not changed:
            return
        for parameter in changed:
            value = parameter.value
            if isinstance(self._dynamic[parameter.name], float):
                value = float(value)
            self._dynamic[parameter.name] = value
        self.pipeline.update_settings(self._settings_from(self._dynamic))
        self.get_logger().info("set " + ", ".join(f"{p.name}={p.value}" for p in changed))

    def _load_radar_config(self) -> RadarConfig:
        p = self._static
        waveform_path = Path(p["waveform_cfg"]) if p["waveform_cfg"] else resources.DEFAULT_WAVEFORM_CFG
        waveform = (
            Waveform.from_ti_cfg(waveform_path)
            if waveform_path.suffix == ".cfg"
            else Waveform.from_coloradar_file(waveform_path)
        )
        antenna = (
            AntennaLayout.from_coloradar_file(p["antenna_cfg"])
            if p["antenna_cfg"]
            else AntennaLayout.coloradar_default()
        )
        coupling = None
        if p["coupling_calib"] == "none":
            coupling = None
        elif p["coupling_calib"]:
            coupling = CouplingCalibration.from_coloradar_file(p["coupling_calib"])
        else:
            default = CouplingCalibration.coloradar_default()
            fits = (default.num_tx, default.num_rx, default.num_doppler_bins) == (
                waveform.num_tx,
                waveform.num_rx,
                waveform.num_chirps_per_frame,
            )
            coupling = default if fits else None
        return RadarConfig(waveform=waveform, antenna=antenna, coupling=coupling)

    # Frames -----------------------------------------------------------------------------------
    def _on_frame(self, msg) -> None:
        """Validate and decode here (well under a millisecond), so a malformed frame never displaces a valid one."""
        self.monitor.frame_received()
        received_s = self.get_clock().now().nanoseconds * 1e-9  # the clock end_to_end uses (sim time too)
        start = time.perf_counter()
        try:
            cube, _, _ = self.pipeline.decode_message(msg)
        except RadarFrameError as exc:
            self.monitor.frame_rejected(f"bad frame: {exc}")
            self.get_logger().warn(f"rejected frame: {exc}", throttle_duration_sec=5.0)
            return
        except Exception as exc:  # an exception escaping a callback would stop the executor
            self.monitor.record_error(f"{type(exc).__name__}: {exc}")
            self.get_logger().error(f"decoding failed: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)
            return
        stamp_s = stamp_to_seconds(msg.header.stamp)
        transport_s = received_s - stamp_s if stamp_s > 0 else None
        decoded = (cube, msg.header, time.perf_counter() - start, transport_s, time.perf_counter())
        with self._slot_lock:
            if self._slot is not None:
                self.monitor.frame_dropped()
            self._slot = decoded
            self._slot_lock.notify()

    def _work(self) -> None:
        while True:
            with self._slot_lock:
                while self._slot is None and not self._stopping:
                    self._slot_lock.wait(timeout=0.5)
                if self._stopping:
                    return
                decoded = self._slot
                self._slot = None
            try:
                self._process(*decoded)
            except RadarFrameError as exc:
                self.monitor.frame_rejected(f"bad frame: {exc}")
                self.get_logger().warn(f"rejected frame: {exc}", throttle_duration_sec=5.0)
            except Exception as exc:  # keep the node alive; report what happened
                self.monitor.record_error(f"{type(exc).__name__}: {exc}")
                self.get_logger().error(f"processing failed: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)

    def _process(self, cube, input_header, decode_s: float, transport_s: float | None, handed_off: float) -> None:
        handoff_s = time.perf_counter() - handed_off
        stamp_s = stamp_to_seconds(input_header.stamp)
        output = self.pipeline.process_cube(cube, stamp_s, input_header.frame_id)
        header = Header()
        header.stamp = input_header.stamp
        header.frame_id = self._static["frame_id"] or input_header.frame_id or "radar"
        start = time.perf_counter()
        self.cloud_publisher.publish(points_to_cloud(output.points, header))
        publish_s = time.perf_counter() - start
        now_s = self.get_clock().now().nanoseconds * 1e-9
        end_to_end = now_s - stamp_s if stamp_s > 0 else None
        timings = {**output.timings_s, "decode": decode_s, "handoff": handoff_s, "publish": publish_s}
        if transport_s is not None:
            timings["transport"] = transport_s
        self.monitor.frame_processed(timings, end_to_end)
        if self._dynamic["publish_images"]:
            self.rah_publisher.publish(image_32fc1(output.rah, header))
            self.bev_publisher.publish(image_32fc1(output.bev, header))
        if self._dynamic["publish_cfar"]:
            self.cfar_publisher.publish(points_to_cloud(self.pipeline.cfar_points(output.cube), header))

    def _publish_diagnostics(self) -> None:
        snapshot = self.monitor.snapshot()
        extra = {
            "Model file": str(self.runner.model_path),
            "Model sha256": self.runner.model_sha256,
            "Execution provider": self.runner.provider,
            "Input topic": self._static["input_topic"],
        }
        values = {**snapshot.values, **extra}
        self.diagnostics.publish(
            [self.diagnostics.status(DIAGNOSTIC_TASK, bytes([snapshot.level]), snapshot.message, values)]
        )
        if snapshot.level == STALE and self.monitor.received:
            self.get_logger().warn(snapshot.message, throttle_duration_sec=10.0)

    def destroy_node(self) -> None:
        with self._slot_lock:
            self._stopping = True
            self._slot_lock.notify_all()
        if self.worker.is_alive():
            self.worker.join(timeout=5.0)
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    try:
        profile = apply_large_frame_profile()
    except FileNotFoundError as exc:
        print(f"{NODE_NAME}: error: {exc}", file=sys.stderr, flush=True)
        return 1
    rclpy.init(args=argv)
    try:
        node = RadarDiffusionNode()
    except NodeStartupError as exc:
        print(f"{NODE_NAME}: error: {exc}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 1
    if profile is not None:
        node.get_logger().info(f"Fast DDS profile for large frames: {profile}")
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
