"""``radar-diffusion export``: training checkpoint -> ONNX model with the metadata the node reads.

Checks onnxruntime against torch (max abs error <= 1e-3 at sigmas from sigma_min to sigma_max).
"""

from __future__ import annotations

import argparse
import json

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--checkpoint", required=True, help="checkpoint.pt of 'radar-diffusion train' (EDM) or 'distill' (consistency)"
    )
    parser.add_argument("--out", required=True, help="ONNX file to write")
    parser.add_argument("--weights", choices=("ema", "model"), default="ema", help="EMA (default) or raw weights")
    parser.add_argument(
        "--threshold", type=float, default=None, help="point threshold on the [0, 1] BEV (default 64/255)"
    )
    parser.add_argument("--opset", type=int, default=17, help="ONNX opset (>= 17, default 17)")
    parser.add_argument("--print-metadata", action="store_true", help="print the metadata JSON")


def run(args: argparse.Namespace) -> int:
    from ..model.export import ExportError, export_checkpoint
    from ..model.training import TrainingError

    try:
        metadata = export_checkpoint(args.checkpoint, args.out, args.weights, args.threshold, args.opset)
    except (ExportError, TrainingError) as exc:
        raise CliError(str(exc)) from None
    from pathlib import Path

    size_mb = Path(args.out).stat().st_size / 1e6
    print(
        f"wrote {args.out}: {metadata['kind']} model, {metadata['preset']} preset, {metadata['parameters'] / 1e6:.2f} M parameters, "
        f"{size_mb:.1f} MB, parity max abs error {metadata['parity_max_abs_error']:.2e}, loss: {metadata['loss']}"
    )
    if args.print_metadata:
        print(json.dumps(metadata, indent=2))
    return 0
