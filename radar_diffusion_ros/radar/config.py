"""Radar configuration: FMCW waveform, antenna layout and coupling calibration as one object.

Sources: RadarCubeMsg fields, ColoRadar's ``waveform_cfg.txt`` / ``antenna_cfg.txt`` /
``coupling_calib.txt``, or a TI mmWave CLI ``.cfg`` (parsed in ``ti_cli.py``: channelCfg, adcCfg, adcbufCfg, profileCfg,
chirpCfg, frameCfg). Every inconsistent or unsupported value raises :class:`RadarConfigError`
naming the field and the file it came from.

Conventions: the cube's tx index is the TDM slot (the order the transmitters fire within one
chirp loop); ``antenna_cfg.txt`` maps that index to a position. Antenna positions are in half
wavelengths of the design frequency; azimuth positions increase towards the radar's left (+y),
elevation positions upwards (+z).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import resources
from .orientation import ArrayOrientation

SPEED_OF_LIGHT_MPS = 299_792_458.0

# Bounds used to reject garbage; generous enough for every TI single-chip device.
MAX_ANTENNAS = 16
MAX_SAMPLES_PER_CHIRP = 4096
MAX_CHIRPS_PER_FRAME = 4096
MAX_SAMPLES_PER_FRAME = 64 * 1024 * 1024


class RadarConfigError(ValueError):
    """An unusable radar configuration; the message names the field and its source."""

    def __init__(self, message: str, field_name: str | None = None, source: str | Path | None = None):
        self.field_name = field_name
        self.source = str(source) if source is not None else None
        where = []
        if field_name:
            where.append(f"field '{field_name}'")
        if source:
            where.append(f"in {source}")
        super().__init__(f"{' '.join(where)}: {message}" if where else message)


def _positive(value: float, name: str, source, integer: bool = False, upper: float | None = None):
    try:
        number = int(value) if integer else float(value)
    except (TypeError, ValueError):
        raise RadarConfigError(f"not a number: {value!r}", name, source) from None
    if integer and float(value) != number:
        raise RadarConfigError(f"must be an integer, got {value!r}", name, source)
    if not math.isfinite(number) or number <= 0:
        raise RadarConfigError(f"must be positive, got {value!r}", name, source)
    if upper is not None and number > upper:
        raise RadarConfigError(f"must be at most {upper:g}, got {value!r}", name, source)
    return number


def _non_negative(value: float, name: str, source) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise RadarConfigError(f"not a number: {value!r}", name, source) from None
    if not math.isfinite(number) or number < 0:
        raise RadarConfigError(f"must be zero or positive, got {value!r}", name, source)
    return number


@dataclass(frozen=True)
class Waveform:
    """One TDM-MIMO FMCW frame: every tx fires once per chirp loop, ``num_chirps_per_frame`` loops."""

    num_rx: int
    num_tx: int
    num_adc_samples_per_chirp: int
    num_chirps_per_frame: int
    adc_sample_frequency_hz: float
    start_frequency_hz: float
    idle_time_s: float
    adc_start_time_s: float
    ramp_end_time_s: float
    frequency_slope_hz_per_s: float
    tx_order: tuple[int, ...] = ()
    frame_period_s: float | None = None
    iq_swap: bool = False
    source: str = "<unknown>"

    def __post_init__(self) -> None:
        src = self.source
        _positive(self.num_rx, "num_rx", src, integer=True, upper=MAX_ANTENNAS)
        _positive(self.num_tx, "num_tx", src, integer=True, upper=MAX_ANTENNAS)
        _positive(self.num_adc_samples_per_chirp, "num_adc_samples_per_chirp", src, True, MAX_SAMPLES_PER_CHIRP)
        _positive(self.num_chirps_per_frame, "num_chirps_per_frame", src, True, MAX_CHIRPS_PER_FRAME)
        _positive(self.adc_sample_frequency_hz, "adc_sample_frequency", src, upper=100e6)
        _positive(self.start_frequency_hz, "start_frequency", src)
        if not 1e9 <= self.start_frequency_hz <= 300e9:
            raise RadarConfigError(
                f"{self.start_frequency_hz:g} Hz is not a mmWave carrier (expected 1-300 GHz)", "start_frequency", src
            )
        _non_negative(self.idle_time_s, "idle_time", src)
        _non_negative(self.adc_start_time_s, "adc_start_time", src)
        _positive(self.ramp_end_time_s, "ramp_end_time", src, upper=1.0)
        _positive(self.frequency_slope_hz_per_s, "frequency_slope", src)
        if self.sampling_time_s + self.adc_start_time_s > self.ramp_end_time_s * (1 + 1e-6):
            raise RadarConfigError(
                f"ADC sampling ends at {1e6 * (self.adc_start_time_s + self.sampling_time_s):.3f} us, after the "
                f"ramp ends at {1e6 * self.ramp_end_time_s:.3f} us (num_adc_samples_per_chirp / adc_sample_frequency "
                "too long)",
                "ramp_end_time",
                src,
            )
        if (
            self.num_rx * self.num_tx * self.num_chirps_per_frame * self.num_adc_samples_per_chirp * 2
            > MAX_SAMPLES_PER_FRAME
        ):
            raise RadarConfigError("frame larger than 64 M int16 samples", "num_chirps_per_frame", src)
        if self.tx_order:
            if len(self.tx_order) != self.num_tx:
                raise RadarConfigError(f"has {len(self.tx_order)} entries but num_tx is {self.num_tx}", "tx_order", src)
            if len(set(self.tx_order)) != len(self.tx_order) or not all(0 <= t < MAX_ANTENNAS for t in self.tx_order):
                raise RadarConfigError(f"must list distinct transmitters, got {list(self.tx_order)}", "tx_order", src)

    # Derived figures -----------------------------------------------------------------------
    @property
    def sampling_time_s(self) -> float:
        return self.num_adc_samples_per_chirp / self.adc_sample_frequency_hz

    @property
    def center_frequency_hz(self) -> float:
        """Carrier frequency at the middle of the sampled part of the chirp."""
        return self.start_frequency_hz + self.frequency_slope_hz_per_s * (
            self.adc_start_time_s + self.sampling_time_s / 2
        )

    @property
    def wavelength_m(self) -> float:
        return SPEED_OF_LIGHT_MPS / self.center_frequency_hz

    @property
    def bandwidth_hz(self) -> float:
        """Swept bandwidth during ADC sampling."""
        return self.frequency_slope_hz_per_s * self.sampling_time_s

    @property
    def range_resolution_m(self) -> float:
        """Range-bin width c * fs / (2 * S * N) of an N-point range FFT of the N samples."""
        return SPEED_OF_LIGHT_MPS / (2 * self.bandwidth_hz)

    @property
    def max_range_m(self) -> float:
        """Unambiguous range of complex sampling, c * fs / (2 * S)."""
        return SPEED_OF_LIGHT_MPS * self.adc_sample_frequency_hz / (2 * self.frequency_slope_hz_per_s)

    @property
    def chirp_period_s(self) -> float:
        """Time from one chirp's start to the next (idle time + ramp end time)."""
        return self.idle_time_s + self.ramp_end_time_s

    @property
    def chirp_loop_period_s(self) -> float:
        """Time between two chirps of the same transmitter (TDM: num_tx chirps)."""
        return self.num_tx * self.chirp_period_s

    @property
    def max_velocity_mps(self) -> float:
        """Unambiguous radial velocity +-lambda / (4 * T_loop)."""
        return self.wavelength_m / (4 * self.chirp_loop_period_s)

    @property
    def velocity_resolution_mps(self) -> float:
        return self.wavelength_m / (2 * self.num_chirps_per_frame * self.chirp_loop_period_s)

    @property
    def frame_duration_s(self) -> float:
        return self.num_chirps_per_frame * self.chirp_loop_period_s

    @property
    def num_samples_int16(self) -> int:
        return 2 * self.num_tx * self.num_rx * self.num_chirps_per_frame * self.num_adc_samples_per_chirp

    @property
    def cube_shape(self) -> tuple[int, int, int, int]:
        return (self.num_tx, self.num_rx, self.num_chirps_per_frame, self.num_adc_samples_per_chirp)

    def same_frame_layout(self, other: Waveform, rel_tol: float = 1e-4) -> bool:
        """True when frames of both waveforms can be processed by the same RAH builder."""
        if self.cube_shape != other.cube_shape:
            return False
        pairs = [
            (self.adc_sample_frequency_hz, other.adc_sample_frequency_hz),
            (self.start_frequency_hz, other.start_frequency_hz),
            (self.frequency_slope_hz_per_s, other.frequency_slope_hz_per_s),
            (self.chirp_period_s, other.chirp_period_s),
            (self.adc_start_time_s + 1e-3, other.adc_start_time_s + 1e-3),
        ]
        return all(math.isclose(a, b, rel_tol=rel_tol) for a, b in pairs)

    def describe(self) -> dict[str, float]:
        return {
            "wavelength_m": self.wavelength_m,
            "range_resolution_m": self.range_resolution_m,
            "max_range_m": self.max_range_m,
            "chirp_period_s": self.chirp_period_s,
            "chirp_loop_period_s": self.chirp_loop_period_s,
            "max_velocity_mps": self.max_velocity_mps,
            "velocity_resolution_mps": self.velocity_resolution_mps,
            "frame_duration_s": self.frame_duration_s,
        }

    # Sources -------------------------------------------------------------------------------
    @classmethod
    def from_message(cls, msg, source: str = "RadarCubeMsg") -> Waveform:
        """From a ``dca1000_device/RadarCubeMsg`` (ROS 1 or ROS 2, or anything with its fields)."""
        try:
            values = dict(
                num_rx=int(msg.num_rx),
                num_tx=int(msg.num_tx),
                num_adc_samples_per_chirp=int(msg.num_adc_samples_per_chirp),
                num_chirps_per_frame=int(msg.num_chirps_per_frame),
                adc_sample_frequency_hz=float(msg.adc_sample_frequency),
                start_frequency_hz=float(msg.start_frequency),
                idle_time_s=float(msg.idle_time),
                adc_start_time_s=float(msg.adc_start_time),
                ramp_end_time_s=float(msg.ramp_end_time),
                frequency_slope_hz_per_s=float(msg.frequency_slope),
                tx_order=tuple(int(t) for t in msg.tx_order),
            )
        except AttributeError as exc:
            raise RadarConfigError(f"message lacks a RadarCubeMsg field ({exc})", None, source) from None
        except (TypeError, ValueError) as exc:
            raise RadarConfigError(f"malformed RadarCubeMsg field ({exc})", None, source) from None
        return cls(**values, source=source)

    @classmethod
    def from_coloradar_file(cls, path: str | Path = resources.DEFAULT_WAVEFORM_CFG) -> Waveform:
        """ColoRadar ``waveform_cfg.txt``: ``key value`` lines."""
        path = Path(path)
        entries = _read_key_values(path)
        keys = {
            "num_rx": "num_rx",
            "num_tx": "num_tx",
            "num_adc_samples_per_chirp": "num_adc_samples_per_chirp",
            "num_chirps_per_frame": "num_chirps_per_frame",
            "adc_sample_frequency": "adc_sample_frequency_hz",
            "start_frequency": "start_frequency_hz",
            "idle_time": "idle_time_s",
            "adc_start_time": "adc_start_time_s",
            "ramp_end_time": "ramp_end_time_s",
            "frequency_slope": "frequency_slope_hz_per_s",
        }
        values = {}
        for key, attr in keys.items():
            if key not in entries:
                raise RadarConfigError("missing", key, path)
            tokens = entries[key]
            if len(tokens) != 1:
                raise RadarConfigError(f"expected one value, got {' '.join(tokens)!r}", key, path)
            values[attr] = _parse_number(tokens[0], key, path, integer=attr.startswith("num_"))
        return cls(**values, source=str(path))

    @classmethod
    def from_ti_cfg(cls, path: str | Path) -> Waveform:
        """A TI mmWave CLI ``.cfg`` (SDK 3.x, xWR18xx): one TDM-MIMO profile, one frame type."""
        from .ti_cli import TiMmwaveConfig

        return TiMmwaveConfig.from_file(path).waveform()


def _parse_number(token: str, name: str, source, integer: bool = False):
    try:
        value = float(token)
    except ValueError:
        raise RadarConfigError(f"not a number: {token!r}", name, source) from None
    if not math.isfinite(value):
        raise RadarConfigError(f"not finite: {token!r}", name, source)
    if integer:
        if value != int(value):
            raise RadarConfigError(f"must be an integer, got {token!r}", name, source)
        return int(value)
    return value


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="strict")
    except FileNotFoundError:
        raise RadarConfigError("file not found", None, path) from None
    except IsADirectoryError:
        raise RadarConfigError("is a directory, expected a file", None, path) from None
    except UnicodeDecodeError:
        raise RadarConfigError("not a text file", None, path) from None
    except OSError as exc:
        raise RadarConfigError(f"cannot read ({exc.strerror})", None, path) from None


def _read_key_values(path: Path) -> dict[str, list[str]]:
    entries: dict[str, list[str]] = {}
    for line in _read_text(path).splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, *tokens = line.split()
        if key in entries:
            raise RadarConfigError("given twice", key, path)
        entries[key] = tokens
    return entries


@dataclass(frozen=True)
class AntennaLayout:
    """Antenna positions ``[azimuth, elevation]`` in half wavelengths of ``design_frequency_hz``.

    ``tx_positions[t]`` belongs to cube tx index t (the TDM slot), ``rx_positions[r]`` to rx r.
    """

    rx_positions: np.ndarray
    tx_positions: np.ndarray
    design_frequency_hz: float = 76.8e9
    source: str = "<unknown>"

    def __post_init__(self) -> None:
        for name in ("rx_positions", "tx_positions"):
            array = np.asarray(getattr(self, name), dtype=np.float64)
            if array.ndim != 2 or array.shape[1] != 2 or not 1 <= array.shape[0] <= MAX_ANTENNAS:
                raise RadarConfigError(f"expected 1-{MAX_ANTENNAS} rows of [azimuth, elevation]", name, self.source)
            if not np.all(np.isfinite(array)) or np.abs(array).max() > 1000:
                raise RadarConfigError("positions must be finite and within 1000 half wavelengths", name, self.source)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        _positive(self.design_frequency_hz, "F_design", self.source)
        virtual = self.virtual_positions
        if len({tuple(p) for p in virtual}) != len(virtual):
            raise RadarConfigError("two tx/rx pairs share a virtual position", "tx", self.source)

    @property
    def num_rx(self) -> int:
        return self.rx_positions.shape[0]

    @property
    def num_tx(self) -> int:
        return self.tx_positions.shape[0]

    @property
    def virtual_positions(self) -> np.ndarray:
        """``(num_tx * num_rx, 2)`` positions of the virtual array, ordered ``[tx][rx]``."""
        return (self.tx_positions[:, None, :] + self.rx_positions[None, :, :]).reshape(-1, 2)

    @property
    def element_spacing_m(self) -> float:
        """One position unit: half a wavelength at the design frequency."""
        return SPEED_OF_LIGHT_MPS / self.design_frequency_hz / 2

    def describe(self) -> dict[str, object]:
        virtual = self.virtual_positions
        rows = sorted({float(e) for e in virtual[:, 1]})
        return {
            "num_virtual_elements": int(len(virtual)),
            "elevation_rows": rows,
            "azimuth_elements_per_row": [int(np.sum(virtual[:, 1] == e)) for e in rows],
            "azimuth_aperture_half_wavelengths": float(np.ptp(virtual[:, 0]) + 1),
        }

    @classmethod
    def coloradar_default(cls) -> AntennaLayout:
        return cls.from_coloradar_file(resources.DEFAULT_ANTENNA_CFG)

    @classmethod
    def from_coloradar_file(cls, path: str | Path) -> AntennaLayout:
        """ColoRadar ``antenna_cfg.txt``: ``num_rx``, ``num_tx``, ``F_design`` (GHz), ``rx i az el``, ``tx i az el``."""
        path = Path(path)
        header: dict[str, str] = {}
        rx: dict[int, tuple[float, float]] = {}
        tx: dict[int, tuple[float, float]] = {}
        for line_no, line in enumerate(_read_text(path).splitlines(), 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            key, *tokens = line.split()
            if key in ("rx", "tx"):
                if len(tokens) != 3:
                    raise RadarConfigError(f"line {line_no}: expected '{key} <index> <azimuth> <elevation>'", key, path)
                index = _parse_number(tokens[0], f"{key} index", path, integer=True)
                position = (
                    _parse_number(tokens[1], f"{key} azimuth", path),
                    _parse_number(tokens[2], f"{key} elevation", path),
                )
                table = rx if key == "rx" else tx
                if index in table:
                    raise RadarConfigError(f"line {line_no}: index {index} given twice", key, path)
                table[index] = position
            elif key in ("num_rx", "num_tx", "F_design"):
                if len(tokens) != 1:
                    raise RadarConfigError(f"line {line_no}: expected one value", key, path)
                header[key] = tokens[0]
            else:
                raise RadarConfigError(f"line {line_no}: unknown key", key, path)
        for key in ("num_rx", "num_tx", "F_design"):
            if key not in header:
                raise RadarConfigError("missing", key, path)
        num_rx = _parse_number(header["num_rx"], "num_rx", path, integer=True)
        num_tx = _parse_number(header["num_tx"], "num_tx", path, integer=True)
        for key, table, count in (("rx", rx, num_rx), ("tx", tx, num_tx)):
            if sorted(table) != list(range(count)):
                raise RadarConfigError(
                    f"expected indices 0..{count - 1} (num_{key} = {count}), got {sorted(table)}", key, path
                )
        design_ghz = _parse_number(header["F_design"], "F_design", path)
        return cls(
            rx_positions=np.array([rx[i] for i in range(num_rx)]),
            tx_positions=np.array([tx[i] for i in range(num_tx)]),
            design_frequency_hz=design_ghz * 1e9,
            source=str(path),
        )


@dataclass(frozen=True)
class CouplingCalibration:
    """Antenna-coupling signature to subtract after the range FFT, complex ``[tx, rx, range bin]``.

    ColoRadar measured it after a periodic Blackman window and an unnormalised FFT, so it only
    applies to range FFTs computed that way (``window``). Entry ``k`` belongs to range FFT bin
    ``k + first_range_bin``: ARPG's processing drops the DC bin before it subtracts the signature
    (``removeNegativeSpectrum`` then ``removeAntennaCoupling`` in their CUDA heatmap kernels).
    """

    signature: np.ndarray
    num_doppler_bins: int
    window: str = "blackman"
    source: str = "<unknown>"
    first_range_bin: int = 1

    def __post_init__(self) -> None:
        signature = np.asarray(self.signature, dtype=np.complex64)
        if signature.ndim != 3 or 0 in signature.shape:
            raise RadarConfigError("expected a non-empty [tx, rx, range bin] array", "data", self.source)
        if not np.all(np.isfinite(signature)):
            raise RadarConfigError("contains non-finite values", "data", self.source)
        signature.setflags(write=False)
        object.__setattr__(self, "signature", signature)
        if not isinstance(self.first_range_bin, (int, np.integer)) or not 0 <= self.first_range_bin <= 1:
            raise RadarConfigError(f"must be 0 or 1, got {self.first_range_bin!r}", "first_range_bin", self.source)

    @property
    def num_tx(self) -> int:
        return self.signature.shape[0]

    @property
    def num_rx(self) -> int:
        return self.signature.shape[1]

    @property
    def num_range_bins(self) -> int:
        return self.signature.shape[2]

    @classmethod
    def coloradar_default(cls) -> CouplingCalibration:
        return cls.from_coloradar_file(resources.DEFAULT_COUPLING_CALIB)

    @classmethod
    def from_coloradar_file(cls, path: str | Path) -> CouplingCalibration:
        """ColoRadar ``coupling_calib.txt``: ``key:value`` lines, ``data:`` re,im pairs ``[tx][rx][bin]``."""
        path = Path(path)
        fields: dict[str, str] = {}
        for line in _read_text(path).splitlines():
            line = line.strip()
            if not line:
                continue
            if ":" not in line:
                raise RadarConfigError(f"expected 'key:value', got {line[:40]!r}", None, path)
            key, value = line.split(":", 1)
            fields[key.strip()] = value.strip()
        for key in ("num_tx", "num_rx", "num_range_bins", "num_doppler_bins", "data"):
            if key not in fields:
                raise RadarConfigError("missing", key, path)
        num_tx = _parse_number(fields["num_tx"], "num_tx", path, integer=True)
        num_rx = _parse_number(fields["num_rx"], "num_rx", path, integer=True)
        num_bins = _parse_number(fields["num_range_bins"], "num_range_bins", path, integer=True)
        num_doppler = _parse_number(fields["num_doppler_bins"], "num_doppler_bins", path, integer=True)
        for name, value, upper in (
            ("num_tx", num_tx, MAX_ANTENNAS),
            ("num_rx", num_rx, MAX_ANTENNAS),
            ("num_range_bins", num_bins, MAX_SAMPLES_PER_CHIRP),
        ):
            _positive(value, name, path, integer=True, upper=upper)
        tokens = [t for t in re.split(r"[,\s]+", fields["data"]) if t]
        expected = 2 * num_tx * num_rx * num_bins
        if len(tokens) != expected:
            raise RadarConfigError(
                f"has {len(tokens)} numbers, expected {expected} (2 x num_tx x num_rx x num_range_bins)", "data", path
            )
        try:
            values = np.array([float(t) for t in tokens], dtype=np.float64)
        except ValueError as exc:
            raise RadarConfigError(f"not a number ({exc})", "data", path) from None
        signature = (values[0::2] + 1j * values[1::2]).reshape(num_tx, num_rx, num_bins)
        return cls(signature=signature, num_doppler_bins=num_doppler, source=str(path))


@dataclass(frozen=True)
class RadarConfig:
    """Everything needed to interpret a frame: waveform, antenna layout and its mounting, optional coupling."""

    waveform: Waveform
    antenna: AntennaLayout = field(default_factory=AntennaLayout.coloradar_default)
    coupling: CouplingCalibration | None = None
    orientation: ArrayOrientation = field(default_factory=ArrayOrientation)

    def __post_init__(self) -> None:
        object.__setattr__(self, "orientation", ArrayOrientation.parse(self.orientation))
        wf, ant = self.waveform, self.antenna
        if (wf.num_tx, wf.num_rx) != (ant.num_tx, ant.num_rx):
            raise RadarConfigError(
                f"waveform ({wf.source}) has {wf.num_tx} tx x {wf.num_rx} rx but the antenna layout has "
                f"{ant.num_tx} tx x {ant.num_rx} rx",
                "num_tx" if wf.num_tx != ant.num_tx else "num_rx",
                ant.source,
            )
        if self.coupling is not None:
            cp = self.coupling
            if (cp.num_tx, cp.num_rx) != (wf.num_tx, wf.num_rx):
                raise RadarConfigError(
                    f"coupling calibration is {cp.num_tx} tx x {cp.num_rx} rx, the waveform {wf.num_tx} x {wf.num_rx}",
                    "num_tx" if cp.num_tx != wf.num_tx else "num_rx",
                    cp.source,
                )
            if cp.num_doppler_bins != wf.num_chirps_per_frame:
                raise RadarConfigError(
                    f"coupling calibration was measured with {cp.num_doppler_bins} chirps per frame, the waveform has "
                    f"{wf.num_chirps_per_frame}",
                    "num_doppler_bins",
                    cp.source,
                )

    @classmethod
    def coloradar(cls, with_coupling: bool = True, orientation: ArrayOrientation | str | None = None) -> RadarConfig:
        """The ColoRadar AWR1843BOOST configuration shipped with the package (ColoRadar mounting by default)."""
        return cls(
            waveform=Waveform.from_coloradar_file(resources.DEFAULT_WAVEFORM_CFG),
            antenna=AntennaLayout.coloradar_default(),
            coupling=CouplingCalibration.coloradar_default() if with_coupling else None,
            orientation=ArrayOrientation.parse(orientation),
        )

    @classmethod
    def from_files(
        cls,
        waveform: str | Path | None = None,
        antenna: str | Path | None = None,
        coupling: str | Path | None | bool = True,
        orientation: ArrayOrientation | str | None = None,
    ) -> RadarConfig:
        """Build from files; ``waveform`` may be a ColoRadar ``waveform_cfg.txt`` or a TI ``.cfg``.

        ``None`` means the packaged ColoRadar default; ``coupling=False`` disables coupling removal.
        """
        waveform_path = Path(waveform) if waveform else resources.DEFAULT_WAVEFORM_CFG
        if waveform_path.suffix == ".cfg":
            wf = Waveform.from_ti_cfg(waveform_path)
        else:
            wf = Waveform.from_coloradar_file(waveform_path)
        ant = AntennaLayout.from_coloradar_file(antenna) if antenna else AntennaLayout.coloradar_default()
        if coupling is False or coupling is None:
            cp = None
        elif coupling is True:
            cp = (
                CouplingCalibration.coloradar_default()
                if wf.num_chirps_per_frame == 128 and wf.num_tx == 3 and wf.num_rx == 4
                else None
            )
        else:
            cp = CouplingCalibration.from_coloradar_file(coupling)
        return cls(waveform=wf, antenna=ant, coupling=cp, orientation=ArrayOrientation.parse(orientation))

    def with_waveform(self, waveform: Waveform) -> RadarConfig:
        return replace(self, waveform=waveform)

    def with_orientation(self, orientation: ArrayOrientation | str) -> RadarConfig:
        return replace(self, orientation=ArrayOrientation.parse(orientation))
