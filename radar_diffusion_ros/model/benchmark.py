"""Latency of one model inference: onnxruntime next to torch eager, small and paper presets, in one run.

Random weights unless a trained model is given (timing does not depend on the weights). Also the
wall-time ratio of one-step consistency sampling to Heun sampling of the EDM teacher.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from ..grid import PolarGrid
from .consistency import ConsistencyFunction
from .edm import DiffusionConfig, EDMDenoiser
from .export import build_metadata, export_model
from .runner import ConsistencyRunner, EDMRunner
from .unet import UNet, count_parameters, preset_config


def _random_model(preset: str, kind: str, history: int, seed: int = 0):
    torch.manual_seed(seed)
    net = UNet(preset_config(preset, history_frames=history))
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(0.0, 0.02)
    cls = EDMDenoiser if kind == "edm" else ConsistencyFunction
    return cls(net, DiffusionConfig()).eval()


def _stats(seconds: list[float]) -> dict:
    ms = np.asarray(seconds) * 1e3
    return {
        "mean_ms": float(ms.mean()),
        "p50_ms": float(np.percentile(ms, 50)),
        "p95_ms": float(np.percentile(ms, 95)),
        "n": len(ms),
    }


def _time(fn, repeats: int, warmup: int = 2) -> dict:
    for _ in range(warmup):
        fn()
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        seconds.append(time.perf_counter() - start)
    return _stats(seconds)


def run_benchmark(
    threads: int = 2,
    repeats: int = 20,
    paper_repeats: int = 3,
    heun_steps: int = 40,
    heun_repeats: int = 2,
    history: int = 1,
    progress=print,
) -> dict:
    torch.set_num_threads(threads)
    grid = PolarGrid()
    h, w = grid.shape
    rah01 = np.random.default_rng(0).random((history, h, w), dtype=np.float32)
    rows, ratio = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for preset, n in (("small", repeats), ("paper", paper_repeats)):
            model = _random_model(preset, "consistency", history)
            path = Path(tmp) / f"{preset}_cd.onnx"
            export_model(
                model, path, build_metadata(model, grid, training={"note": "random weights (benchmark)"}), check=False
            )
            runner = ConsistencyRunner(path, threads=threads)
            x = torch.randn(1, 1, h, w) * 80.0
            sigma = torch.full((1,), 80.0)
            cond = torch.from_numpy(rah01[None] * 2 - 1)
            progress(f"timing {preset} ({count_parameters(model) / 1e6:.2f} M parameters) ...")
            with torch.no_grad():
                eager = _time(lambda m=model, x=x, sigma=sigma, cond=cond: m(x, sigma, cond), n, warmup=1)
            ort_stats = _time(lambda r=runner: r.predict(rah01, num_steps=1), n, warmup=1)
            size_mb = path.stat().st_size / 1e6
            rows.append(
                {
                    "preset": preset,
                    "parameters": count_parameters(model),
                    "onnx_mb": size_mb,
                    "engine": f"onnxruntime {runner.provider} ({threads} threads)",
                    **ort_stats,
                }
            )
            rows.append(
                {
                    "preset": preset,
                    "parameters": count_parameters(model),
                    "onnx_mb": size_mb,
                    "engine": f"torch {torch.__version__} eager ({threads} threads)",
                    **eager,
                }
            )
            if preset == "small":
                teacher = _random_model(preset, "edm", history)
                edm_path = Path(tmp) / "small_edm.onnx"
                export_model(
                    teacher,
                    edm_path,
                    build_metadata(teacher, grid, training={"note": "random weights (benchmark)"}),
                    check=False,
                )
                edm_runner = EDMRunner(edm_path, threads=threads)
                progress(f"timing Heun-{heun_steps} of the small EDM teacher ...")
                heun = _time(lambda r=edm_runner: r.predict(rah01, num_steps=heun_steps), heun_repeats, warmup=0)
                ratio = {
                    "one_step_ms": ort_stats["mean_ms"],
                    "heun_steps": heun_steps,
                    "heun_ms": heun["mean_ms"],
                    "ratio": heun["mean_ms"] / ort_stats["mean_ms"],
                }
    return {"rows": rows, "ratio": ratio, "threads": threads, "grid": list(grid.shape), "history": history}


def format_table(result: dict) -> str:
    lines = [
        f"One inference (batch 1, {result['grid'][0]} x {result['grid'][1]}, history {result['history']}), {result['threads']} CPU threads:",
        "",
        "| preset | parameters | ONNX size | engine | mean ms | p50 ms | p95 ms | runs |",
        "|---|---:|---:|---|---:|---:|---:|---:|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['preset']} | {r['parameters'] / 1e6:.2f} M | {r['onnx_mb']:.1f} MB | {r['engine']} | {r['mean_ms']:.1f} | {r['p50_ms']:.1f} | {r['p95_ms']:.1f} | {r['n']} |"
        )
    q = result["ratio"]
    if q:
        lines += [
            "",
            f"small preset, onnxruntime: one-step consistency {q['one_step_ms']:.1f} ms vs Heun-{q['heun_steps']} EDM "
            f"({2 * q['heun_steps'] - 1} network calls) {q['heun_ms']:.0f} ms: ratio {q['ratio']:.0f} x",
        ]
    return "\n".join(lines)
