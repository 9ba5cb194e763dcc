"""Re-card the shipped default model after the radar convention changed (issue 11), without retraining.

The model was trained on data simulated with TI's upright sign in both the simulator and the RAH, so
its RAHs were radar-frame images like those of the ColoRadar convention. This script records that
and the evidence:

1. stamps ``array_orientation: coloradar`` into both shipped ONNX models' metadata (and drops the
   training machine's absolute paths from it),
2. replaces ``evaluation.json``'s test-split numbers with an ``evaluate`` report on the same test
   sequences simulated in the ColoRadar convention, keeping the previous numbers next to them,
   and regenerates the spot check from that dataset's seeds,
3. rewrites the evaluation and spot-check sections of ``MODEL_CARD.md``.

Run (the test split alone, the shipped model's seeds; then evaluate with the model's own OS-CFAR
parameters, since the test split has no training frames to tune on):

    radar-diffusion simulate --out data/sim_test --sequences 14 --frames 105 --seed 0 --workers 2 \
        --store-adc all --adc-stride 5 --splits test
    radar-diffusion evaluate --dataset data/sim_test --cfar-params cfar.json --num-samples 4 --out runs/reeval
    python scripts/reevaluate_shipped_model.py --dataset data/sim_test --evaluation runs/reeval
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import onnx

from radar_diffusion_ros import resources
from radar_diffusion_ros.cli.model_card import targets
from radar_diffusion_ros.data.dataset import read_meta
from radar_diffusion_ros.eval.evaluate import portable_path
from radar_diffusion_ros.eval.spot_check import spot_check
from radar_diffusion_ros.model.runner import METADATA_KEY, ConsistencyRunner, EDMRunner


def stamp_metadata(path: Path, updates: dict) -> dict:
    model = onnx.load(str(path))
    entry = next(p for p in model.metadata_props if p.key == METADATA_KEY)
    metadata = json.loads(entry.value)
    training = metadata.get("training", {})
    teacher = metadata.get("teacher") if isinstance(metadata.get("teacher"), dict) else {}
    for record, key, keep in ((training, "checkpoint", 2), (training, "dataset", 1), (teacher, "path", 2)):
        value = record.get(key)
        if isinstance(value, str) and value.startswith("/"):
            record[key] = "/".join(Path(value).parts[-keep:])  # no paths of the training machine
    metadata.update(updates)
    entry.value = json.dumps(metadata)
    onnx.save(model, str(path))
    return metadata


def summary_line(summary: dict, name: str) -> str:
    row = summary[name]["all"]
    return f"CD {row['chamfer_m']:.3f} m / HD {row['hausdorff_m']:.3f} m / F {row['f_score']:.3f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, required=True, help="the test split simulated in the new convention")
    parser.add_argument("--evaluation", type=Path, required=True, help="radar-diffusion evaluate output on it")
    parser.add_argument("--teacher-steps", type=int, default=18, help="Heun steps of the spot check (as evaluated)")
    args = parser.parse_args()

    models = resources.MODELS_DIR
    old = json.loads((models / "evaluation.json").read_text())
    report = json.loads((args.evaluation / "summary.json").read_text())
    meta = read_meta(args.dataset)
    note = (
        "trained on data simulated with TI's upright sign in simulator and RAH alike (radar-frame RAHs); "
        "re-evaluated on the same test sequences simulated in the ColoRadar convention"
    )
    for name in ("default_cd.onnx", "default_edm.onnx"):
        stamp_metadata(models / name, {"array_orientation": meta.array_orientation, "array_orientation_note": note})
    model = ConsistencyRunner(models / "default_cd.onnx")
    teacher = EDMRunner(models / "default_edm.onnx")

    cfar_params = report["cfar"]["params"]
    spot = spot_check(args.dataset, meta, cfar_params, model, teacher, args.teacher_steps)
    summary = report["summary"]
    training_dataset = dict(old["dataset"], path=Path(old["dataset"]["path"]).name)
    evaluation = {
        "dataset": {
            "path": portable_path(args.dataset),
            "split": "test",
            "frames": int(sum(s.num_frames for s in meta.sequences)),
            "array_orientation": meta.array_orientation,
        },
        "training_dataset": training_dataset,
        "test_split": summary,
        "cfar": {"params": cfar_params, "tuning": dict(old["cfar"], params=None, note="tuned at training time")},
        "spot_check": spot,
        "previous_evaluation": {
            "array_orientation": "ti_upright",
            "dataset": training_dataset,
            "test_split": {name: {"all": rows["all"]} for name, rows in old["test_split"].items()},
        },
        "model_sha256": model.model_sha256,
        "teacher_sha256": teacher.model_sha256,
    }
    (models / "evaluation.json").write_text(json.dumps(evaluation, indent=2))

    card_path = models / "MODEL_CARD.md"
    card = card_path.read_text()
    table = (args.evaluation / "table.md").read_text().strip()
    comparison = "\n".join(
        f"| {name} | {summary_line(old['test_split'], name)} | {summary_line(summary, name)} |"
        for name in old["test_split"]
        if name in summary
    )
    evaluation_section = f"""## Evaluation on the held-out simulated test split

Re-evaluated after the radar convention changed to ColoRadar's (docs/orientation.md): the same 15 test
sequences (seeds of the training dataset) simulated with the ColoRadar rig's mounting
(`radar-diffusion simulate ... --splits test`), the model's OS-CFAR parameters as tuned at training
time (`--cfar-params`), `scripts/reevaluate_shipped_model.py`. Ground truth: the BEV target's occupied
pixel centres; CD / HD in metres, F-score at 0.1 m. The mean of 4 still uses the one-step threshold
(its own tuned threshold needs the training split; `train-default` now tunes it).

{table}

Before and after the convention change (all scenes; before: the same sequences simulated and
processed with TI's upright sign, as the model was trained): the model was trained with left/right
flip augmentation on radar-frame RAHs, so it carries over unchanged; its metadata now names the
mounting (`array_orientation: coloradar`).

| method | before (ti_upright) | after (coloradar) |
| --- | --- | --- |
{comparison}
"""
    card = re.sub(
        r"## Evaluation on the held-out simulated test split\n.*?(?=\nTargets of the issue)",
        evaluation_section,
        card,
        flags=re.S,
    )
    rows = "\n".join(
        f"| {name} | {m['chamfer_m']:.3f} | {m['hausdorff_m']:.3f} | {m['f_score']:.3f} |"
        for name, m in spot["metrics"].items()
    )
    spot_section = f"""## Spot check (reproducible without the dataset)

{len(spot["frames"])} test frames (the first test sequence of each scene kind, every 20th frame): their radar frames and
RAHs are simulated again, bit for bit, from the dataset's seeds (ColoRadar mounting), their BEV targets are in
evaluation.json; `test/test_model_card.py` regenerates them and checks these numbers.

| method | CD (m) | HD (m) | F-score |
| --- | ---: | ---: | ---: |
{rows}
"""
    cd_name, edm_name = "CD (1 step)", next((k for k in summary if k.startswith("EDM")), None)
    target_lines = "\n".join(targets(summary, cd_name, edm_name))
    multi = [k for k in summary if k.startswith("CD (1 step, mean of")]
    if multi:
        multi_lines = "\n".join(targets(summary, multi[0], edm_name))
        target_lines += (
            f"\n\nThe same targets for `{multi[0]}` (K noise seeds in one batch, the node's `num_samples`):\n\n"
            + multi_lines
        )
    card = re.sub(
        r"(Targets of the issue[^\n]*\n\n).*?(?=\n### OS-CFAR tuning)",
        lambda m: m.group(1) + target_lines + "\n",
        card,
        flags=re.S,
    )
    card = re.sub(
        r"## Spot check \(reproducible without the dataset\)\n.*?(?=\n## Limits)", spot_section, card, flags=re.S
    )
    card = re.sub(
        r"Evaluation on /work/[^\s]* \(test split\)", f"Evaluation on {portable_path(args.dataset)} (test split)", card
    )
    card_path.write_text(card)
    print(f"stamped {meta.array_orientation}; evaluation.json and MODEL_CARD.md rewritten")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
