"""``radar-diffusion model-card``: install a trained default model with its card and evaluation.

Copies ``default_cd.onnx`` / ``default_edm.onnx`` of a ``train-default`` run into the package's
``models/``, evaluates a reproducible spot check (test frames regenerated from the dataset's
seeds, see ``eval/spot_check.py``), and writes ``MODEL_CARD.md`` and ``evaluation.json`` from the
run's ``recipe.json`` and a ``radar-diffusion evaluate`` report of the whole test split.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
from pathlib import Path

from ..eval.model_card import (
    cfar_tuning_lines,
    format_value,
    lineage_lines,
    readme_block,
    scene_verdicts,
    targets,
    update_readme,
)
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
    parser.add_argument(
        "--hardware", help="the training hardware, for the card (default: what the teacher's metadata records)"
    )
    parser.add_argument(
        "--readme",
        type=Path,
        default=resources.PACKAGE_DIR.parent / "README.md",
        help="README whose model-card block is rewritten with the evaluation (default: the repository's; "
        "'none' to leave it alone)",
    )
    parser.add_argument("--notes", type=Path, help="Markdown appended to the card's limits (analysis, next steps)")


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
    teacher_training = teacher.metadata.training or {}
    hardware = args.hardware or teacher_training.get("hardware") or f"{platform.machine()} CPU"
    kinds = sorted({s.scene for s in meta.sequences})
    band = meta.bev_params.get("min_height_above_floor_m")
    target_text = (
        f"obstacle band: {band} m above the floor to {meta.bev_params.get('max_height_m')} m above the radar"
        if band is not None
        else "the paper's (floor and ceiling removed, +-20 deg elevation)"
    )
    per_scene, scene_verdict = scene_verdicts(summary, cd_name)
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
        f"| training data | simulated ColoRadar-like dataset, {recipe.get('dataset', {}).get('frames')} training frames "
        f"({', '.join(kinds)}), sha256 {str(recipe.get('dataset', {}).get('sha256'))[:16]}...; scene weights "
        f"{recipe['recipe'].get('scene_weights') or 'none (uniform)'} |",
        f"| BEV target | {target_text} |",
        f"| teacher | EDM, {recipe['recipe']['teacher_steps']} steps, batch {recipe['recipe']['batch_size']}, RAdam lr {recipe['recipe']['teacher_lr']}, EMA {recipe['recipe']['ema_decay']}, occupied-pixel loss weight {recipe['recipe'].get('occupied_weight', 1.0):g} |",
        *lineage_lines(lineage, recipe["recipe"]["teacher_steps"], hardware),
        f"| distillation | consistency distillation, N = {recipe['recipe']['num_scales']}, Heun teacher step, target EMA {recipe['recipe']['target_ema']}, {recipe['recipe']['distill_steps']} steps, lr {recipe['recipe']['distill_lr']}, L2 distance |",
        f"| loss used | {md.loss or md.training.get('loss_used', 'see metadata')} (no LPIPS weights available here; see docs/model.md) |",
        f"| hardware and time | {hardware}; {hours:.1f} h wall clock for this run's training (teacher + distillation) |",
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
        *scene_verdict,
        "",
        *per_scene,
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
        lines.append(
            f"| {name} | {format_value(s['chamfer_m'])} | {format_value(s['hausdorff_m'])} | {format_value(s['f_score'])} |"
        )
    lines += [
        "",
        "## Limits",
        "",
        "Trained on simulated data only (the real ColoRadar dataset cannot be downloaded here). Expect a domain",
        "gap on real recordings: retrain or fine-tune on your own data with `radar-diffusion prepare` + `train-default`.",
    ]
    if args.notes:
        try:
            lines += ["", args.notes.read_text().strip()]
        except OSError as exc:
            raise CliError(f"--notes {args.notes}: {exc.strerror or exc}") from None
    (args.out / "MODEL_CARD.md").write_text("\n".join(lines) + "\n")
    print((args.out / "MODEL_CARD.md").read_text())
    if str(args.readme) != "none":
        frames = sum(v["num_frames"] for k, v in summary["OS-CFAR"].items() if k != "all")
        note = (
            f"{frames} frames of {portable_path(args.dataset)} that keep their ADC, OS-CFAR tuned on its training split"
        )
        try:
            update_readme(args.readme, readme_block(summary, table, cd_name, edm_name, note))
        except (OSError, ValueError) as exc:
            raise CliError(f"--readme {args.readme}: {exc}") from None
        print(f"updated the model section of {args.readme}")
    return 0
