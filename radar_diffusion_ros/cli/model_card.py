"""``radar-diffusion model-card``: install a trained default model with its card and evaluation.

Copies ``default_cd.onnx`` / ``default_edm.onnx`` of a ``train-default`` run into the package's
``models/``, evaluates a reproducible spot check (test frames regenerated from the dataset's
seeds, see ``eval/spot_check.py``), and writes ``MODEL_CARD.md`` and ``evaluation.json`` from the
run's ``recipe.json`` and a ``radar-diffusion evaluate`` report of the whole test split.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shutil
from pathlib import Path

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .. import resources

    parser.add_argument("--run", type=Path, required=True, help="the train-default output directory")
    parser.add_argument("--dataset", type=Path, required=True, help="the dataset it was trained on")
    parser.add_argument(
        "--evaluation", type=Path, required=True, help="the 'radar-diffusion evaluate' output directory"
    )
    parser.add_argument(
        "--out", type=Path, default=resources.MODELS_DIR, help="where the model and card go (default: the package)"
    )
    parser.add_argument("--command-line", default="", help="the commands that made the run, for the card")
    parser.add_argument("--hours", type=float, help="wall-clock hours of the training (default: from the run's logs)")
    parser.add_argument(
        "--teacher-steps",
        type=int,
        default=40,
        help="Heun steps of the teacher in the spot check (default 40, the reference's)",
    )
    parser.add_argument("--hardware", help="the training hardware, for the card (default: this CPU, 2 cores, no GPU)")


def _fmt(value, digits=3) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def targets(summary: dict, cd_name: str, edm_name: str | None) -> list[str]:
    cfar, cd = summary["OS-CFAR"]["all"], summary[cd_name]["all"]
    lines = [
        f"- Chamfer: one-step {cd['chamfer_m']:.3f} m vs OS-CFAR {cfar['chamfer_m']:.3f} m = {cd['chamfer_m'] / cfar['chamfer_m']:.2f} x (target <= 0.5 x): {'met' if cd['chamfer_m'] <= 0.5 * cfar['chamfer_m'] else 'NOT met'}",
        f"- F-score: one-step {cd['f_score']:.3f} vs OS-CFAR {cfar['f_score']:.3f} = {cd['f_score'] / cfar['f_score']:.2f} x (target >= 2 x): {'met' if cd['f_score'] >= 2 * cfar['f_score'] else 'NOT met'}",
        f"- Hausdorff: one-step {cd['hausdorff_m']:.3f} m vs OS-CFAR {cfar['hausdorff_m']:.3f} m (target: below): {'met' if cd['hausdorff_m'] < cfar['hausdorff_m'] else 'NOT met'}",
    ]
    if edm_name:
        edm = summary[edm_name]["all"]
        ratio = cd["chamfer_m"] / edm["chamfer_m"]
        lines.append(
            f"- Chamfer vs its EDM teacher ({edm_name}): {cd['chamfer_m']:.3f} vs {edm['chamfer_m']:.3f} m = {ratio:.2f} x "
            f"(target within 10 %): {'met' if abs(ratio - 1) <= 0.10 else ('NOT met: the student is better' if ratio < 0.9 else 'NOT met')}"
        )
    return lines


def cfar_tuning_lines(cfar: dict) -> list[str]:
    """The model card's OS-CFAR tuning section: the chosen parameters and the top 8 of the grid."""
    tuning, best = cfar.get("tuning", {}), cfar["params"]
    lines = [
        "### OS-CFAR tuning",
        "",
        f"Grid search over `rd_threshold_scale` x `az_threshold_scale` ({len(tuning.get('candidates', []))} candidates) on "
        f"{tuning.get('frames')} training frames with stored ADC, best mean F-score: rd_threshold_scale = {best['rd_threshold_scale']}, "
        f"az_threshold_scale = {best['az_threshold_scale']} (reference defaults 8 and 6).",
        "",
        "| rd scale | az scale | F-score | CD (m) | HD (m) |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    candidates = sorted(
        tuning.get("candidates", []), key=lambda c: -(c["f_score"] if c["f_score"] == c["f_score"] else -1)
    )[:8]
    for c in candidates:
        lines.append(
            f"| {c['params']['rd_threshold_scale']} | {c['params']['az_threshold_scale']} | {_fmt(c['f_score'])} | {_fmt(c['chamfer_m'])} | {_fmt(c['hausdorff_m'])} |"
        )
    return lines + ["", "(top 8 of the grid by F-score; all in evaluation.json)", ""]


def run(args: argparse.Namespace) -> int:

    from ..data.dataset import DatasetError, read_meta
    from ..eval.evaluate import portable_path
    from ..eval.spot_check import spot_check
    from ..model.runner import ConsistencyRunner, EDMRunner, ModelError

    recipe_path = args.run / "recipe.json"
    report_path = args.evaluation / "summary.json"
    for path in (recipe_path, report_path, args.run / "default_cd.onnx", args.run / "default_edm.onnx"):
        if not path.is_file():
            raise CliError(f"{path}: missing")
    recipe = json.loads(recipe_path.read_text())
    report = json.loads(report_path.read_text())
    try:
        meta = read_meta(args.dataset)
    except DatasetError as exc:
        raise CliError(str(exc)) from None
    if meta.provenance.get("source") != "simulator":
        raise CliError(f"{args.dataset}: the spot check needs a simulated dataset (provenance source 'simulator')")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in ("default_cd.onnx", "default_edm.onnx"):
        if args.out.resolve() != args.run.resolve():
            shutil.copy2(args.run / name, args.out / name)
    try:
        model = ConsistencyRunner(args.out / "default_cd.onnx")
        teacher = EDMRunner(args.out / "default_edm.onnx")
    except ModelError as exc:
        raise CliError(str(exc)) from None

    cfar_params = report["cfar"]["params"]
    print("spot check: regenerating test frames from the dataset's seeds ...", flush=True)
    try:
        spot = spot_check(args.dataset, meta, cfar_params, model, teacher, args.teacher_steps)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    summary = report["summary"]
    cd_name = "CD (1 step)" if "CD (1 step)" in summary else next(k for k in summary if k.startswith("CD"))
    multi_names = [k for k in summary if k.startswith("CD (1 step, mean of")]
    edm_name = next((k for k in summary if k.startswith("EDM")), None)
    evaluation = {
        "dataset": {
            "path": portable_path(args.dataset),
            "sha256": recipe.get("dataset", {}).get("sha256"),
            "frames": recipe.get("dataset", {}).get("frames"),
        },
        "test_split": summary,
        "cfar": report["cfar"],
        "spot_check": spot,
        "model_sha256": model.model_sha256,
        "teacher_sha256": teacher.model_sha256,
    }
    (args.out / "evaluation.json").write_text(json.dumps(evaluation, indent=2))

    hours = args.hours
    if hours is None:
        seconds = sum(float(recipe.get(part, {}).get("elapsed_s", 0) or 0) for part in ("teacher", "student"))
        hours = seconds / 3600 if seconds else float("nan")
    table = (args.evaluation / "table.md").read_text()
    md = model.metadata
    lineage = (md.raw.get("teacher") or {}).get("initialized_from")
    lines = [
        "# Default model: one-step consistency model (small preset), distilled from an EDM teacher",
        "",
        "Files: `default_cd.onnx` (the node's default), `default_edm.onnx` (its EDM teacher, for evaluation),",
        "`evaluation.json` (numbers below plus a reproducible spot check).",
        "",
        "| | |",
        "| --- | --- |",
        f"| model | consistency function, preset `{md.preset}`, {md.raw.get('parameters', 0) / 1e6:.2f} M parameters, {(args.out / 'default_cd.onnx').stat().st_size / 1e6:.1f} MB ONNX (opset {md.raw.get('opset')}) |",
        f"| input / output | RAH [1, {md.history_frames}, 128, 128] in [0, 1] (RAHBuilder defaults) / BEV probability [1, 1, 128, 128]; grid 0-16 m, -90..90 deg |",
        f"| point threshold | {md.threshold:.3f} (tuned by F-score on 200 training frames; the paper uses 64/255 = 0.251) |",
        *(
            f"| point threshold, {name[len('CD (1 step, ') : -1]} samples | {t['threshold']:.3f} ({t['source']}) |"
            for name, t in report.get("thresholds", {}).items()
            if name in multi_names
        ),
        f"| training data | simulated ColoRadar-like dataset, {recipe.get('dataset', {}).get('frames')} training frames (hallway, lab, classroom, mine, outdoor), sha256 {str(recipe.get('dataset', {}).get('sha256'))[:16]}... |",
        f"| teacher | EDM, {recipe['recipe']['teacher_steps']} steps, batch {recipe['recipe']['batch_size']}, RAdam lr {recipe['recipe']['teacher_lr']}, EMA {recipe['recipe']['ema_decay']} |",
        *(
            [
                f"| teacher initialized from | {lineage['name']} (sha256 {lineage['sha256'][:16]}..., {lineage['total_steps']} steps "
                f"before, {lineage['total_elapsed_s'] / 3600:.1f} h, {lineage['precision']}): total teacher compute "
                f"{lineage['total_steps'] + recipe['recipe']['teacher_steps']} steps |"
            ]
            if lineage
            else []
        ),
        f"| distillation | consistency distillation, N = {recipe['recipe']['num_scales']}, Heun teacher step, target EMA {recipe['recipe']['target_ema']}, {recipe['recipe']['distill_steps']} steps, lr {recipe['recipe']['distill_lr']}, L2 distance |",
        f"| loss used | {md.loss or md.training.get('loss_used', 'see metadata')} (no LPIPS weights available here; see docs/model.md) |",
        f"| hardware and time | {args.hardware or platform.machine() + ' CPU, 2 cores, no GPU'}; {hours:.1f} h wall clock for training (teacher + distillation) |",
        f"| source revision | {md.source_revision} |",
        "",
        "## How it was made",
        "",
        "```bash",
        args.command_line or "radar-diffusion train-default --dataset <dataset> --out <run>",
        "```",
        "",
        "`train-default` resumes from its checkpoints when run again (teacher/, student/), so a long CPU run can",
        "go in the background and survive interruptions; it prints an ETA for this machine at start.",
        "",
        "## Evaluation on the held-out simulated test split",
        "",
        "Rerun with `radar-diffusion evaluate --dataset <dataset> --out <dir>` (the table below is that command's",
        "`table.md`). Ground truth: the BEV target's occupied pixel centres; CD / HD in metres, F-score at 0.1 m.",
        "",
        table.strip(),
        "",
        "Targets of the issue (one-step model vs OS-CFAR tuned on the training split):",
        "",
        *targets(summary, cd_name, edm_name),
        "",
        *(
            line
            for name in multi_names
            for line in (
                f"The same targets for `{name}` (K noise seeds in one batch, the node's `num_samples`):",
                "",
                *targets(summary, name, edm_name),
                "",
            )
        ),
        *cfar_tuning_lines(report["cfar"]),
    ]
    lines += [
        "## Spot check (reproducible without the dataset)",
        "",
        f"{len(spot['frames'])} test frames (the first test sequence of each scene kind, every 20th frame): their radar frames and",
        "RAHs are simulated again, bit for bit, from the dataset's seeds, their BEV targets are in evaluation.json;",
        "`test/test_model_card.py` regenerates them and checks these numbers.",
        "",
        "| method | CD (m) | HD (m) | F-score |",
        "| --- | ---: | ---: | ---: |",
    ]
    for name, s in spot["metrics"].items():
        lines.append(f"| {name} | {_fmt(s['chamfer_m'])} | {_fmt(s['hausdorff_m'])} | {_fmt(s['f_score'])} |")
    lines += [
        "",
        "## Limits",
        "",
        "Trained on simulated data only (the real ColoRadar dataset cannot be downloaded here). Expect a domain",
        "gap on real recordings: retrain or fine-tune on your own data with `radar-diffusion prepare` + `train-default`.",
    ]
    (args.out / "MODEL_CARD.md").write_text("\n".join(lines) + "\n")
    print((args.out / "MODEL_CARD.md").read_text())
    return 0
