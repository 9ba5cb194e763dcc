"""``radar-diffusion emulate-dca1000``: a DCA1000EVM + radar on 127.0.0.1 for the bridge to talk to."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from . import CliError
from .options import PORT, add_field_options, int_in, positive_float, settings_from_args

DEFAULT_FPGA_CONFIG_PORT = 14096


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--cfg",
        default=None,
        help="radar mmWave CLI .cfg giving the frame layout (default: the packaged xwr18xx example), or 'coloradar' "
        "for ColoRadar's 3x4x128x128 waveform (its .cfg is written to --write-cfg or a temporary file)",
    )
    parser.add_argument("--write-cfg", type=Path, default=None, help="write the .cfg the bridge should use here")
    parser.add_argument(
        "--source",
        default="synthetic",
        help="frames: random | synthetic | a .npy stack | a ColoRadar export folder (single_chip/adc_samples/data)",
    )
    parser.add_argument(
        "--frames", type=int_in(1, what="a frame count"), default=8, help="distinct frames of a random/synthetic source"
    )
    parser.add_argument(
        "--max-frames", type=int_in(1, what="a frame count"), default=None, help="stop streaming after this many frames"
    )
    parser.add_argument("--duration", type=positive_float, default=None, help="exit after this many seconds")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--fps", type=positive_float, default=None, help="frame rate (default: the .cfg's frame period)"
    )
    parser.add_argument(
        "--config-port",
        type=PORT,
        default=DEFAULT_FPGA_CONFIG_PORT,
        help="UDP port of the emulated FPGA (0: any free port)",
    )
    parser.add_argument(
        "--data-port", type=int_in(1, 65535, "a UDP port"), default=4098, help="host UDP port the data is sent to"
    )
    parser.add_argument(
        "--no-radar-uart", action="store_true", help="no emulated radar CLI (the radar streams at once)"
    )
    parser.add_argument("--radar-fail", default=None, help="answer an error to the first radar line starting with this")
    parser.add_argument(
        "--error-status",
        action="append",
        default=[],
        metavar="COMMAND=STATUS",
        help="answer a DCA1000 command (name or number, e.g. CONFIG_FPGA_GEN=1) with this status",
    )
    parser.add_argument("--start-recording", action="store_true", help="stream without waiting for START_RECORD")
    from ..dca1000.emulator import Faults

    helps = {
        "loss": "packet loss probability",
        "reorder": "probability that a packet is held back",
        "reorder_distance": "at most this many packets",
        "duplicate": "packet duplication probability",
        "truncate": "probability that a packet is cut short",
        "restart_every": "restart the capture every N frames (0: never)",
        "restart_mid_frame": "restarts abandon the frame in progress",
    }
    add_field_options(parser, Faults, helps, restart_mid_frame={"action": "store_true"})


def _command_code(text: str) -> int:
    from ..dca1000.protocol import Command

    try:
        return Command[text.upper()].value
    except KeyError:
        try:
            return int(text, 0)
        except ValueError:
            raise CliError(f"--error-status: unknown DCA1000 command {text!r}") from None


def _waveform(args):
    from .. import resources
    from ..dca1000.radar_cli import coloradar_cfg_text
    from ..dca1000.session import load_radar_cfg
    from ..radar.config import RadarConfigError

    if args.cfg == "coloradar":
        path = args.write_cfg or Path(tempfile.mkdtemp(prefix="dca1000_emulator_")) / "coloradar_awr1843.cfg"
        path.write_text(coloradar_cfg_text())
    else:
        path = Path(args.cfg) if args.cfg else resources.EXAMPLE_TI_CFG
        if args.write_cfg:
            args.write_cfg.write_text(path.read_text())
            path = args.write_cfg
    try:
        return path, load_radar_cfg(path, require_lvds=False)[1]
    except RadarConfigError as exc:
        raise CliError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    from ..dca1000.emulator import Dca1000Emulator, EmulatorError, Faults, open_source

    cfg_path, waveform = _waveform(args)
    error_status = {}
    for item in args.error_status:
        name, _, status = item.partition("=")
        try:
            error_status[_command_code(name)] = int(status, 0)
        except ValueError:
            raise CliError(f"--error-status {item!r}: expected COMMAND=STATUS") from None
    try:
        faults = settings_from_args(Faults, args)
        source = open_source(args.source, waveform, args.frames, args.seed)
        emulator = Dca1000Emulator(
            source,
            data_port=args.data_port,
            config_port=args.config_port,
            fps=args.fps,
            faults=faults,
            error_status=error_status,
            radar_uart=not args.no_radar_uart,
            radar_fail=args.radar_fail,
            max_frames=args.max_frames,
        )
    except (EmulatorError, OSError) as exc:
        raise CliError(str(exc)) from None
    _print_connection(emulator, source, waveform, cfg_path, args.data_port)
    emulator.serve(args.duration, start_recording=args.start_recording)
    print(emulator.summary())
    return 0


def _print_connection(emulator, source, waveform, cfg_path, data_port: int) -> None:
    """Where the emulator listens and the dca1000_bridge command line that connects to it."""
    host, port = emulator.config_address
    bridge_args = [
        "-p host_ip:=127.0.0.1",
        "-p fpga_ip:=127.0.0.1",
        "-p config_port:=0",
        f"-p fpga_config_port:={port}",
        f"-p data_port:={data_port}",
        f"-p radar_cfg:={cfg_path}",
    ]
    if emulator.radar_port:
        bridge_args.append(f"-p radar_port:={emulator.radar_port}")
    print(f"DCA1000 emulator: FPGA config on {host}:{port}, data to 127.0.0.1:{data_port}")
    print(
        f"frames: {source.name}, {' x '.join(map(str, waveform.cube_shape))} at {1 / emulator.frame_period_s:.2f} frames/s"
    )
    if emulator.radar_port:
        print(f"radar CLI (pseudo-terminal): {emulator.radar_port}")
    print("bridge: dca1000_bridge --ros-args " + " ".join(bridge_args), flush=True)
