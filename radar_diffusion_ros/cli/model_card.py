"""``radar-diffusion model-card``: install a trained default model with its card and evaluation.

Parses the options into :class:`~radar_diffusion_ros.eval.card_install.ModelCardSettings`; the
workflow (copy the models, spot check, evaluation.json, MODEL_CARD.md, README block) is
:func:`~radar_diffusion_ros.eval.card_install.install_model`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CliError
from .options import settings_from_args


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
    from ..eval.card_install import ModelCardError, ModelCardSettings, install_model

    readme = None if str(args.readme) == "none" else args.readme
    try:
        card = install_model(settings_from_args(ModelCardSettings, args, readme=readme))
    except ModelCardError as exc:
        raise CliError(str(exc)) from None
    print(card.read_text())
    return 0
