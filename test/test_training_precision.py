"""Mixed-precision training: bf16 autocast agrees with fp32, resumes across precisions, benchmark-train."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from model_helpers import make_dataset

from radar_diffusion_ros.cli import main as cli_main
from radar_diffusion_ros.data.dataset import torch_dataset
from radar_diffusion_ros.model.benchmark_train import format_table, run_benchmark_train
from radar_diffusion_ros.model.consistency import ConsistencyFunction, consistency_distillation_loss
from radar_diffusion_ros.model.edm import EDMDenoiser, bev_to_model, edm_loss, rah_to_model
from radar_diffusion_ros.model.precision import MixedPrecision, cpu_has_bf16, resolve_precision
from radar_diffusion_ros.model.training import TrainConfig, TrainingError, load_checkpoint, read_log, train
from radar_diffusion_ros.model.unet import UNet, preset_config

SHAPE = (16, 16)
# bf16 keeps 8 bits of mantissa (relative rounding 2^-9 = 0.2 % per operation); through the U-Net
# the loss of a batch moves by a few tenths of a percent. Stated tolerance: 1 % relative (measured: 1e-4 EDM, 3e-3 CD).
BF16_LOSS_TOLERANCE = 0.01


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("precision") / "ds", shape=SHAPE, train_frames=(8, 8), seed=4)


def _batch(dataset):
    data = torch_dataset(dataset, "train", 1)
    rah = torch.stack([data[i]["rah"] for i in range(8)])
    bev = torch.stack([data[i]["bev"] for i in range(8)])
    return rah_to_model(rah), bev_to_model(bev)


def _losses(model_fn, precision: str) -> list[float]:
    mixed = MixedPrecision(precision, torch.device("cpu"))
    g = torch.Generator().manual_seed(11)
    with torch.no_grad(), mixed.autocast():
        return [float(model_fn(g)) for _ in range(4)]


def test_bf16_and_fp32_losses_agree_on_a_fixed_batch(dataset):
    rah, bev = _batch(dataset)
    torch.manual_seed(0)
    net = UNet(preset_config("small", image_size=SHAPE[0]))
    with torch.no_grad():  # non-zero output layer, so the network's numerics matter
        for p in net.parameters():
            p.add_(torch.randn_like(p) * 0.02)
    teacher = EDMDenoiser(net).eval()
    student = ConsistencyFunction(UNet(net.config)).eval()
    student.net.load_state_dict(net.state_dict())
    target = ConsistencyFunction(UNet(net.config)).eval()
    target.net.load_state_dict(net.state_dict())
    for name, fn in (
        ("edm", lambda g: edm_loss(teacher, bev, rah, g)[0]),
        ("cd", lambda g: consistency_distillation_loss(student, target, teacher, bev, rah, g, 10)[0]),
    ):
        fp32, bf16 = _losses(fn, "fp32"), _losses(fn, "bf16")
        worst = max(abs(a - b) / abs(a) for a, b in zip(fp32, bf16, strict=True))
        print(f"\n{name}: fp32 {fp32} vs bf16 {bf16}: worst relative difference {worst:.2e}")
        assert worst < BF16_LOSS_TOLERANCE, name
        assert fp32 != bf16, f"{name}: autocast had no effect"


def test_precision_choice_follows_the_hardware():
    cpu = torch.device("cpu")
    assert resolve_precision("auto", cpu) == ("bf16" if cpu_has_bf16() else "fp32")
    assert resolve_precision("fp32", cpu) == "fp32" and resolve_precision("bf16", cpu) == "bf16"
    with pytest.raises(TrainingError, match="fp16 needs a CUDA device"):
        resolve_precision("fp16", cpu)
    with pytest.raises(TrainingError, match="precision must be one of"):
        TrainConfig(mode="edm", dataset="d", out="o", precision="fp8")


def test_resume_across_precisions_keeps_fp32_weights(dataset, tmp_path):
    out = tmp_path / "run"
    common = dict(mode="edm", dataset=str(dataset), out=str(out), batch_size=4, lr=1e-3, log_every=1, preview=False)
    for steps, precision in ((2, "fp32"), (4, "bf16"), (5, "fp32")):
        summary = train(TrainConfig(steps=steps, precision=precision, **common), progress=False)
        assert summary["step"] == steps and summary["precision"] == precision
    checkpoint = load_checkpoint(out / "checkpoint.pt")
    assert checkpoint["precision"] == "fp32" and checkpoint["step"] == 5
    for key in ("model", "ema"):
        assert {v.dtype for v in checkpoint[key].values() if v.is_floating_point()} == {torch.float32}, key
    moments = [v for s in checkpoint["optimizer"]["state"].values() for v in s.values() if torch.is_tensor(v)]
    assert moments and all(v.dtype == torch.float32 for v in moments if v.is_floating_point())
    rows = read_log(out / "log.csv")[1]
    assert [(r["step"], r["precision"]) for r in rows] == [
        ("1", "fp32"),
        ("2", "fp32"),
        ("3", "bf16"),
        ("4", "bf16"),
        ("5", "fp32"),
    ]


def test_benchmark_train_puts_fp32_and_bf16_side_by_side(capsys, monkeypatch):
    import radar_diffusion_ros.model.benchmark_train as benchmark_train

    kwargs = dict(steps=1, warmup=0, threads=1, shape=SHAPE, cases=(("small", 2),), progress=print)
    result = run_benchmark_train(include_emulated=True, **kwargs)
    assert [r["precision"] for r in result["rows"]] == ["fp32", "bf16"]
    assert all(r["steps_per_s"] > 0 and r["n"] == 1 for r in result["rows"])
    table = format_table(result)
    assert "| small | " in table and "| fp32 |" in table and "| bf16 |" in table and "1.00 x" in table
    assert all(r["gflop_per_s"] == pytest.approx(r["gflop_per_step"] / r["mean_s"]) for r in result["rows"])
    assert result["device"].count("CPUs") == 1  # the CPU model is named: the numbers depend on it

    # Without hardware bf16 the emulated row is left out by default, and the table says why.
    monkeypatch.setattr(benchmark_train, "cpu_has_bf16", lambda: False)
    result = run_benchmark_train(**kwargs)
    assert [r["precision"] for r in result["rows"]] == ["fp32"]
    assert "skipped: bf16: this CPU has no native bf16" in format_table(result)
    monkeypatch.setattr(benchmark_train, "cpu_has_bf16", lambda: True)
    assert [r["precision"] for r in run_benchmark_train(**kwargs)["rows"]] == ["fp32", "bf16"]
    assert cli_main(["benchmark-train", "--steps", "0"]) == 2
    assert "--steps must be >= 1" in capsys.readouterr().err


def test_training_step_gflop_is_forward_and_backward_work_of_the_convolutions():
    from radar_diffusion_ros.model.benchmark_train import training_step_gflop
    from radar_diffusion_ros.model.edm import DiffusionConfig, EDMDenoiser
    from radar_diffusion_ros.model.unet import UNet, preset_config

    gflop = training_step_gflop("small", 2, SHAPE)
    assert training_step_gflop("small", 4, SHAPE) == pytest.approx(2 * gflop, rel=1e-9)
    # Hand count of the forward convolutions (2 x MACs); backward costs about twice the forward
    # (input and weight gradients), attention and embeddings add a little.
    net = UNet(preset_config("small", image_size=SHAPE[0]))
    forward_flop = []

    def count(module, _inputs, output):
        k = module.kernel_size[0] * module.kernel_size[1]
        forward_flop.append(2 * output.numel() * module.in_channels // module.groups * k)

    for module in net.modules():
        if isinstance(module, torch.nn.Conv2d):
            module.register_forward_hook(count)
    EDMDenoiser(net, DiffusionConfig())(torch.zeros(2, 1, *SHAPE), torch.ones(2), torch.zeros(2, 1, *SHAPE))
    assert 2.7 < gflop / (sum(forward_flop) / 1e9) < 3.3


def test_benchmark_train_variants_compute_the_same_loss_and_time_the_trainer_loop(dataset):
    kwargs = dict(steps=2, warmup=0, threads=1, shape=SHAPE, cases=(("small", 2),), progress=lambda *_: None)
    result = run_benchmark_train(variants=("eager", "channels_last"), dataset=str(dataset), **kwargs)
    rows = {(r["variant"], r["loop"]): r for r in result["rows"]}
    assert set(rows) == {(v, loop) for v in ("eager", "channels_last") for loop in ("bare step", "trainer")}
    # NHWC changes the memory layout, not the arithmetic (beyond rounding).
    assert abs(rows[("channels_last", "bare step")]["loss_vs_eager_fp32"]) < 1e-4
    assert all(r["n"] == 2 and r["mean_s"] > 0 for r in result["rows"])
    table = format_table(result)
    assert "| channels_last | trainer |" in table and "| eager | bare step |" in table and "+0.00 %" in table
    with pytest.raises(ValueError, match="unknown variant"):
        run_benchmark_train(variants=("jit",), **kwargs)


def test_a_run_trains_and_resumes_with_channels_last(dataset, tmp_path):
    base = dict(mode="edm", dataset=str(dataset), preset="small", batch_size=4, lr=1e-4, log_every=1, preview=False)
    plain = train(TrainConfig(out=str(tmp_path / "plain"), steps=3, **base), progress=False)
    nhwc = train(TrainConfig(out=str(tmp_path / "nhwc"), steps=3, channels_last=True, **base), progress=False)
    a, b = load_checkpoint(Path(plain["checkpoint"])), load_checkpoint(Path(nhwc["checkpoint"]))
    for name, tensor in a["model"].items():
        assert torch.allclose(tensor, b["model"][name], atol=1e-5), name
    # The layout may change on resume (a speed setting, not part of the method).
    train(TrainConfig(out=str(tmp_path / "nhwc"), steps=4, **base), progress=False)
    assert [int(r["step"]) for r in read_log(tmp_path / "nhwc" / "log.csv")[1]][-1] == 4
