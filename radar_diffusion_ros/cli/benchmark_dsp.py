"""``radar-diffusion benchmark-dsp``: DSP time per ColoRadar-size frame vs the reference numpy chain."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ..hardware import describe_cpu


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=200, help="timed frames per implementation (default 200)")
    parser.add_argument(
        "--reference-frames", type=int, default=20, help="timed frames of the slow reference (default 20)"
    )
    parser.add_argument("--out", type=Path, help="also write the table as Markdown here")


def timings_ms(function, inputs, warmup: int = 3) -> np.ndarray:
    for i in range(warmup):
        function(inputs[i % len(inputs)])
    times = []
    for i in range(len(inputs)):
        start = time.perf_counter()
        function(inputs[i])
        times.append(time.perf_counter() - start)
    return np.asarray(times) * 1e3


def run(args: argparse.Namespace) -> int:
    from ..radar.adc import cube_to_samples, samples_to_cube
    from ..radar.cfar import OSCFARDetector
    from ..radar.config import RadarConfig
    from ..radar.rah import RAHBuilder
    from ..radar.reference import reference_rah
    from ..sim.point_targets import point_scatterer_cube

    config = RadarConfig.coloradar()
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(8):
        k = 300
        cube = point_scatterer_cube(
            config,
            rng.uniform(1, 15, k),
            rng.uniform(-1.4, 1.4, k),
            rng.uniform(5, 40, k),
            rng.uniform(-2, 2, k),
            noise_std=4.0,
            rng=rng,
        )
        samples.append(cube_to_samples(cube))
    inputs = [samples[i % len(samples)] for i in range(args.frames)]
    builder = RAHBuilder(config)
    cfar = OSCFARDetector(builder)
    waveform = config.waveform

    decode = timings_ms(lambda s: samples_to_cube(s, waveform), inputs)
    cubes = [samples_to_cube(s, waveform) for s in samples]
    rah = timings_ms(builder, [cubes[i % len(cubes)] for i in range(args.frames)])
    full = timings_ms(lambda s: builder(samples_to_cube(s, waveform)), inputs)
    ref_inputs = [cubes[i % len(cubes)] for i in range(args.reference_frames)]
    reference = timings_ms(lambda c: reference_rah(c, config.antenna), ref_inputs, warmup=1)
    cfar_times = timings_ms(cfar.detect, ref_inputs, warmup=1)

    def row(name, values):
        return f"| {name} | {np.percentile(values, 50):.2f} | {np.percentile(values, 95):.2f} | {len(values)} |"

    ratio = np.percentile(reference, 50) / np.percentile(rah, 50)
    lines = [
        f"DSP per ColoRadar-size frame (3 TX x 4 RX x 128 chirps x 128 samples), {describe_cpu()}, "
        f"numpy {np.__version__}",
        "",
        "| stage | p50 (ms) | p95 (ms) | frames |",
        "| --- | ---: | ---: | ---: |",
        row("decode (int16 -> complex cube)", decode),
        row("RAH (range FFT, coupling, Doppler + TDM, covariance beamforming, resample, normalise)", rah),
        row("decode + RAH", full),
        row("reference numpy chain (range, Doppler, 2-D 32-pt angle FFT, power sum)", reference),
        row("OS-CFAR baseline (RD rank filter + azimuth CFAR)", cfar_times),
        "",
        f"RAH speed-up over the reference chain (p50): {ratio:.1f}x",
    ]
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0
