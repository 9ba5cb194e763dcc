"""``radar-diffusion benchmark-model``: latency of one model inference per execution provider and torch eager.

Times the default (small) model and the paper preset (random weights) in one run on each
``--providers`` configuration (default: CPU, OpenVINO fp32, OpenVINO bf16; missing ones are
listed as skipped), plus the wall-time ratio of one-step consistency sampling to Heun sampling
of the EDM teacher. Prints a table and writes ``benchmark_model.md`` into ``--out`` when given.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threads", type=int, default=2, help="intra-op threads for both engines (default 2)")
    parser.add_argument("--repeats", type=int, default=20, help="timed runs of the small preset (default 20)")
    parser.add_argument("--paper-repeats", type=int, default=3, help="timed runs of the paper preset (default 3)")
    parser.add_argument("--heun-steps", type=int, default=40, help="Heun steps of the EDM comparison (default 40)")
    parser.add_argument("--history", type=int, default=1, help="RAH frames per input (default 1)")
    parser.add_argument(
        "--providers",
        nargs="+",
        default=None,
        metavar="PROVIDER",
        help="provider configurations to time side by side (default: CPUExecutionProvider "
        "openvino:precision=fp32 openvino:precision=bf16)",
    )
    parser.add_argument("--model", type=Path, help="the small model to time (default: packaged default_cd.onnx)")
    parser.add_argument("--out", default=None, help="directory for benchmark_model.md and .json")


def run(args: argparse.Namespace) -> int:
    from .. import resources
    from ..model.benchmark import DEFAULT_PROVIDERS, format_table, run_benchmark
    from ..model.providers import ProviderError, parse_providers
    from ..model.runner import ModelError

    try:
        providers = [str(spec) for spec in parse_providers(args.providers or DEFAULT_PROVIDERS)]
        result = run_benchmark(
            args.threads,
            args.repeats,
            args.paper_repeats,
            args.heun_steps,
            history=args.history,
            providers=providers,
            small_model=args.model or resources.DEFAULT_MODEL,
        )
    except (ProviderError, ModelError) as exc:
        raise CliError(str(exc)) from None
    table = format_table(result)
    print(table)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "benchmark_model.md").write_text("# radar-diffusion benchmark-model\n\n" + table + "\n")
        (out / "benchmark_model.json").write_text(json.dumps(result, indent=2))
        print(f"wrote {out / 'benchmark_model.md'}")
    return 0
