"""AWR1843 LVDS stream order <-> ColoRadar ``samples`` order.

Over 2 LVDS lanes with complex 16-bit samples the radar streams, per frame: chirp by chirp in firing
order (loop 0: TDM slot 0, 1, ..., loop 1: ...), within a chirp receiver by receiver, within a
receiver the samples in groups of 4 int16 holding two samples as ``I0 I1 Q0 Q1`` (``Q0 Q1 I0 I1``
with the ADC buffer's IQ swap). ColoRadar's ``samples`` are interleaved ``I, Q`` ordered
``[tx][rx][chirp][sample]`` (see :mod:`radar_diffusion_ros.radar.adc`); the tx index is the TDM slot.
"""

from __future__ import annotations

import numpy as np

from ..radar.config import Waveform

IQ_ORDERS = ("auto", "i_first", "q_first")
_LE_INT16 = np.dtype("<i2")


def frame_bytes(waveform: Waveform) -> int:
    """Bytes of one frame in the LVDS stream: num_tx * num_rx * chirps * samples * 4."""
    return 2 * waveform.num_samples_int16


def resolve_iq_order(order: str, waveform: Waveform) -> bool:
    """True when the stream carries Q before I; ``auto`` follows the ``.cfg``'s adcbufCfg SampleSwap."""
    if order == "auto":
        return bool(waveform.iq_swap)
    if order == "i_first":
        return False
    if order == "q_first":
        return True
    raise ValueError(f"IQ order {order!r} is not one of {', '.join(IQ_ORDERS)}")


def _lvds_shape(waveform: Waveform) -> tuple[int, ...]:
    num_tx, num_rx, num_chirps, num_samples = waveform.cube_shape
    if num_samples % 2:
        raise ValueError(f"{num_samples} samples per chirp: 2-lane LVDS needs an even number")
    return (num_chirps, num_tx, num_rx, num_samples // 2, 2, 2)  # loop, slot, rx, pair, I/Q, lane


def lvds_to_samples(stream, waveform: Waveform, q_first: bool = False) -> np.ndarray:
    """One frame of LVDS bytes or int16 -> ColoRadar ``samples`` (int16, I first, ``[tx][rx][chirp][sample]``)."""
    data = np.frombuffer(stream, dtype=_LE_INT16) if not isinstance(stream, np.ndarray) else stream
    if data.dtype == np.uint8:
        data = data.view(_LE_INT16)
    expected = waveform.num_samples_int16
    if data.size != expected:
        raise ValueError(f"LVDS frame has {data.size} int16 values, expected {expected}")
    lanes = data.reshape(_lvds_shape(waveform))
    if q_first:
        lanes = lanes[:, :, :, :, ::-1, :]
    ordered = lanes.transpose(1, 2, 0, 3, 5, 4)  # slot, rx, loop, pair, lane, I/Q
    return np.ascontiguousarray(ordered, dtype=np.int16).reshape(-1)


def samples_to_lvds(samples: np.ndarray, waveform: Waveform, q_first: bool = False) -> np.ndarray:
    """ColoRadar ``samples`` -> one frame of the LVDS stream as little-endian int16 (the inverse)."""
    data = np.asarray(samples, dtype=np.int16).reshape(-1)
    if data.size != waveform.num_samples_int16:
        raise ValueError(f"samples has {data.size} int16 values, expected {waveform.num_samples_int16}")
    num_chirps, num_tx, num_rx, pairs, _, _ = _lvds_shape(waveform)
    ordered = data.reshape(num_tx, num_rx, num_chirps, pairs, 2, 2)  # slot, rx, loop, pair, lane, I/Q
    lanes = ordered.transpose(2, 0, 1, 3, 5, 4)  # loop, slot, rx, pair, I/Q, lane
    if q_first:
        lanes = lanes[:, :, :, :, ::-1, :]
    return np.ascontiguousarray(lanes, dtype=_LE_INT16).reshape(-1)
