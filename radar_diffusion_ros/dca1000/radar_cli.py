"""The radar's TI mmWave CLI over its UART (pyserial), and ``.cfg`` text for a given waveform.

The mmWave SDK demo echoes each command, prints ``Done`` when it accepted it (possibly after an
``Ignored: ...`` note), or an error (``Error <code>``, ``... is not recognized as a CLI command``,
``Invalid usage ...``), then its prompt ``mmwDemo:/>``.
"""

from __future__ import annotations

import re
import time
from dataclasses import replace
from pathlib import Path

from ..radar.config import Waveform
from ..radar.ti_cli import TiCliLine, TiMmwaveConfig

DEFAULT_BAUD = 115200
PROMPT = ":/>"
_ERROR = re.compile(r"error|not recognized|invalid|exception|unknown", re.IGNORECASE)


class RadarCliError(RuntimeError):
    """The radar did not accept a CLI line; the message names the line and the radar's answer."""

    def __init__(self, message: str, line: TiCliLine | None = None, answer: str = ""):
        self.line = line
        self.answer = answer
        super().__init__(message)


class RadarCli:
    """A TI mmWave CLI session on a serial port (the radar's "user" UART, 115200 baud by default)."""

    def __init__(self, port: str, baud: int = DEFAULT_BAUD, timeout_s: float = 2.0, start_timeout_s: float = 10.0):
        if not port:
            raise RadarCliError("no radar CLI serial port given")
        self.port = port
        self.baud = int(baud)
        self.timeout_s = float(timeout_s)
        self.start_timeout_s = float(start_timeout_s)
        self._serial = None

    def open(self) -> RadarCli:
        if self._serial is not None:
            return self
        import serial

        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=0.05, write_timeout=self.timeout_s)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise RadarCliError(f"cannot open the radar CLI port {self.port} at {self.baud} baud: {exc}") from None
        return self

    def close(self) -> None:
        if self._serial is not None:
            self._serial.close()
            self._serial = None

    def __enter__(self) -> RadarCli:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def send(self, text: str, timeout_s: float | None = None) -> list[str]:
        """Send one command line; return the answer's lines once ``Done`` came, or raise :class:`RadarCliError`."""
        import serial

        port = self.open()._serial
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        try:
            port.reset_input_buffer()
            port.write(text.encode("ascii") + b"\n")
            port.flush()
        except (serial.SerialException, OSError) as exc:
            raise RadarCliError(f"cannot write to the radar CLI port {self.port}: {exc}") from None
        except UnicodeEncodeError:
            raise RadarCliError(f"command is not ASCII: {text!r}") from None
        received = b""
        deadline = time.monotonic() + timeout_s
        error_seen = None
        while time.monotonic() < deadline:
            try:
                chunk = port.read(port.in_waiting or 1)
            except (serial.SerialException, OSError) as exc:
                raise RadarCliError(f"cannot read from the radar CLI port {self.port}: {exc}") from None
            if not chunk:
                continue
            received += chunk
            lines = _answer_lines(received, text)
            if error_seen is None and any(_ERROR.search(line) for line in lines):
                error_seen = time.monotonic()
                deadline = min(deadline, error_seen + 0.2)  # collect the rest of the error message
            if error_seen is None and "Done" in lines:
                return lines
            if error_seen is not None and received.rstrip().endswith(PROMPT.encode()):
                break
        lines = _answer_lines(received, text)
        if error_seen is not None:
            raise RadarCliError(f"radar answered {' | '.join(lines)!r}", answer="\n".join(lines))
        raise RadarCliError(
            f"no 'Done' from the radar within {timeout_s:g} s"
            + (f" (it answered {' | '.join(lines)!r})" if lines else " (no answer: is the port the radar's CLI UART?)"),
            answer="\n".join(lines),
        )

    def configure(self, config: TiMmwaveConfig, start: bool = True) -> bool:
        """Send the ``.cfg`` lines in order; ``sensorStart`` only when ``start``. Returns whether the file has one.

        On the first line the radar rejects, raises :class:`RadarCliError` naming the line number and text.
        """
        has_start = False
        for line in config.lines:
            if line.command == "sensorStart":
                has_start = True
                if not start:
                    continue
            self.send_line(line, config.path)
        return has_start

    def send_line(self, line: TiCliLine, source: str = "<cfg>") -> list[str]:
        timeout = self.start_timeout_s if line.command == "sensorStart" else None
        try:
            return self.send(line.text, timeout)
        except RadarCliError as exc:
            raise RadarCliError(
                f"radar rejected line {line.line_no} of {source}: {line.text!r}: {exc}", line, exc.answer
            ) from None

    def start_sensor(self) -> None:
        self.send("sensorStart", self.start_timeout_s)

    def stop_sensor(self) -> None:
        self.send("sensorStop")


def _answer_lines(received: bytes, command: str) -> list[str]:
    text = received.decode("ascii", errors="replace").replace("\r", "\n")
    lines = []
    for raw in text.split("\n"):
        line = raw.strip()
        if PROMPT in line:
            line = line.rsplit(PROMPT, 1)[1].strip()
        if line and line != command.strip():
            lines.append(line)
    return lines


def ti_cfg_for_waveform(waveform: Waveform, frame_period_s: float | None = None) -> str:
    """A mmWave CLI ``.cfg`` (xWR18xx SDK 3.x) that makes the radar stream frames of ``waveform`` to a DCA1000.

    Generated, not measured: TX power and RX gain take TI's defaults (``profileCfg`` txOutPower 0,
    rxGain 30). The chirps fire in ``waveform.tx_order`` (TI transmitter indices; ``0..num_tx-1`` if empty).
    """
    tx_order = list(waveform.tx_order) if waveform.tx_order else list(range(waveform.num_tx))
    period_s = frame_period_s or waveform.frame_period_s or max(0.1, 1.2 * waveform.frame_duration_s)
    if period_s < waveform.frame_duration_s:
        raise ValueError(
            f"frame period {period_s:g} s is shorter than the frame's chirps ({waveform.frame_duration_s:g} s)"
        )
    wf = waveform
    rx_mask = (1 << waveform.num_rx) - 1
    tx_mask = sum(1 << t for t in tx_order)
    lines = [
        f"% Generated by radar_diffusion_ros for {Path(waveform.source).name}",
        "sensorStop",
        "flushCfg",
        "dfeDataOutputMode 1",
        f"channelCfg {rx_mask} {tx_mask} 0",
        "adcCfg 2 1",
        f"adcbufCfg -1 0 {int(waveform.iq_swap)} 1 1",
        f"profileCfg 0 {wf.start_frequency_hz / 1e9:.6g} {wf.idle_time_s * 1e6:.6g} {wf.adc_start_time_s * 1e6:.6g} "
        f"{wf.ramp_end_time_s * 1e6:.6g} 0 0 {wf.frequency_slope_hz_per_s / 1e12:.6g} 1 {wf.num_adc_samples_per_chirp} "
        f"{int(round(wf.adc_sample_frequency_hz / 1e3))} 0 0 30",
    ]
    lines += [f"chirpCfg {slot} {slot} 0 0 0 0 0 {1 << tx}" for slot, tx in enumerate(tx_order)]
    lines += [
        f"frameCfg 0 {len(tx_order) - 1} {waveform.num_chirps_per_frame} 0 {period_s * 1e3:.6g} 1 0",
        "lvdsStreamCfg -1 0 1 0",
        "sensorStart",
    ]
    return "\n".join(lines) + "\n"


def coloradar_waveform() -> Waveform:
    """ColoRadar's single-chip waveform (packaged ``waveform_cfg.txt``) at 10 frames/s.

    TDM slots fire TI transmitters 0, 2, 1: on the AWR1843BOOST TX1 and TX3 sit 4 half wavelengths
    apart in azimuth and TX2 is raised, which is ColoRadar's ``antenna_cfg.txt`` tx order.
    """
    return replace(Waveform.from_coloradar_file(), tx_order=(0, 2, 1), frame_period_s=0.1)


def coloradar_cfg_text() -> str:
    """A mmWave CLI ``.cfg`` for :func:`coloradar_waveform` (generated; see :func:`ti_cfg_for_waveform`)."""
    return ti_cfg_for_waveform(coloradar_waveform())
