"""Training-step throughput: fp32 next to bf16 (and fp16 on CUDA) autocast, small and paper presets, in one run.

A step is what the trainer does: forward and loss under autocast, backward, RAdam step, on random
weights and data (the time does not depend on them). Warm-up steps are run first and not counted.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from ..hardware import describe_cpu
from .consistency import ConsistencyFunction, consistency_distillation_loss
from .edm import DiffusionConfig, EDMDenoiser, edm_loss
from .precision import MixedPrecision, bf16_supported, cpu_has_bf16, resolve_precision
from .unet import UNet, count_parameters, preset_config

CASES = (("small", 16), ("paper", 4))


def time_training_steps(
    preset: str,
    batch_size: int,
    shape: tuple[int, int] = (128, 128),
    precision: str = "fp32",
    device: str | torch.device = "cpu",
    steps: int = 3,
    warmup: int = 1,
    mode: str = "edm",
    history_frames: int = 1,
    num_scales: int = 40,
) -> list[float]:
    """Seconds of each of ``steps`` training steps (``mode`` edm or cd) after ``warmup`` uncounted ones."""
    device = torch.device(device)
    h, w = shape
    torch.manual_seed(0)
    net_config = preset_config(preset, history_frames=history_frames, image_size=h)
    teacher = EDMDenoiser(UNet(net_config), DiffusionConfig()).to(device)
    if mode == "edm":
        model = teacher
    else:
        teacher.requires_grad_(False).eval()
        model = ConsistencyFunction(UNet(net_config), DiffusionConfig()).to(device)
        target = ConsistencyFunction(UNet(net_config), DiffusionConfig()).to(device).requires_grad_(False)
    model.train()
    mixed = MixedPrecision(resolve_precision(precision, device), device)
    optimizer = torch.optim.RAdam(model.parameters(), lr=1e-6, foreach=True)
    g = torch.Generator().manual_seed(0)
    bev = (torch.rand(batch_size, 1, h, w, generator=g) > 0.9).float().to(device) * 2 - 1
    rah = (torch.rand(batch_size, history_frames, h, w, generator=g) * 2 - 1).to(device)

    def one_step() -> None:
        with mixed.autocast():
            if mode == "edm":
                loss = edm_loss(model, bev, rah, g)[0]
            else:
                loss = consistency_distillation_loss(model, target, teacher, bev, rah, g, num_scales)[0]
        optimizer.zero_grad(set_to_none=True)
        mixed.backward(loss)
        mixed.step(optimizer)
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    seconds = []
    for i in range(warmup + steps):
        start = time.perf_counter()
        one_step()
        if i >= warmup:
            seconds.append(time.perf_counter() - start)
    return seconds


def precisions_to_compare(device: torch.device, include_emulated: bool = False) -> list[str]:
    """fp32 and every reduced precision this device can train in (CPU bf16 without hardware support on request)."""
    names = ["fp32", "bf16"] if include_emulated or cpu_has_bf16() else ["fp32"]
    if device.type == "cuda":
        names = ["fp32"] + (["bf16"] if bf16_supported(device) else []) + ["fp16"]
    return names


def run_benchmark_train(
    steps: int = 3,
    warmup: int = 1,
    threads: int = 2,
    device: str = "cpu",
    shape: tuple[int, int] = (128, 128),
    cases=CASES,
    mode: str = "edm",
    progress=print,
    include_emulated: bool = False,
) -> dict:
    torch.set_num_threads(threads)
    dev = torch.device(device)
    rows = []
    for preset, batch in cases:
        parameters = count_parameters(UNet(preset_config(preset, image_size=shape[0])))
        for precision in precisions_to_compare(dev, include_emulated):
            progress(f"timing {mode} steps: {preset} preset, batch {batch}, {precision} ...")
            seconds = np.asarray(time_training_steps(preset, batch, shape, precision, dev, steps, warmup, mode))
            rows.append(
                {
                    "preset": preset,
                    "parameters": parameters,
                    "batch_size": batch,
                    "precision": precision,
                    "mean_s": float(seconds.mean()),
                    "min_s": float(seconds.min()),
                    "max_s": float(seconds.max()),
                    "steps_per_s": float(1.0 / seconds.mean()),
                    "images_per_s": float(batch / seconds.mean()),
                    "n": len(seconds),
                }
            )
    for row in rows:
        base = next(r for r in rows if r["preset"] == row["preset"] and r["precision"] == "fp32")
        row["speed_up"] = base["mean_s"] / row["mean_s"]
    name = torch.cuda.get_device_name(dev) if dev.type == "cuda" else f"{describe_cpu()}, {threads} threads"
    skipped = []
    if dev.type == "cpu" and "bf16" not in precisions_to_compare(dev, include_emulated):
        skipped.append(
            "bf16: this CPU has no native bf16 (AVX512-BF16 or AMX); torch would emulate it, far slower than fp32"
        )
    return {
        "rows": rows,
        "skipped": skipped,
        "device": name,
        "cpu_bf16": cpu_has_bf16(),
        "shape": list(shape),
        "mode": mode,
        "steps": steps,
        "warmup": warmup,
        "torch": torch.__version__,
    }


def format_table(result: dict) -> str:
    h, w = result["shape"]
    lines = [
        f"Training steps ({result['mode']}: forward + loss under autocast, backward, RAdam), {h} x {w}, "
        f"{result['device']}, torch {result['torch']}; {result['steps']} timed steps after {result['warmup']} "
        f"warm-up (native CPU bf16: {'yes' if result['cpu_bf16'] else 'no'}):",
        "",
        "| preset | parameters | batch | precision | s / step (mean) | min - max s | steps / s | images / s | vs fp32 |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['preset']} | {r['parameters'] / 1e6:.2f} M | {r['batch_size']} | {r['precision']} | {r['mean_s']:.3f} | "
            f"{r['min_s']:.3f} - {r['max_s']:.3f} | {r['steps_per_s']:.3g} | {r['images_per_s']:.3g} | {r['speed_up']:.2f} x |"
        )
    lines += [f"\nskipped: {reason} (--include-emulated times it anyway)" for reason in result.get("skipped", [])]
    return "\n".join(lines)
