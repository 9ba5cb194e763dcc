"""Execution provider settings: the NAME[:KEY=VALUE,...] syntax, one-line errors, fall-back, OpenVINO."""

from __future__ import annotations

import numpy as np
import onnxruntime as ort
import pytest
from node_helpers import export_tiny_model

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.grid import PolarGrid
from radar_diffusion_ros.model.providers import (
    CPU,
    OPENVINO,
    ProviderError,
    ProviderSpec,
    parse_provider,
    parse_providers,
    resolve_providers,
)
from radar_diffusion_ros.model.runner import ConsistencyRunner, ModelError

GRID = PolarGrid(num_range_bins=16, num_azimuth_bins=16, max_range_m=8.0)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return export_tiny_model(tmp_path_factory.mktemp("providers") / "tiny.onnx", GRID)


def _openvino_state() -> str:
    """``usable``, ``no_device`` (the plugin is installed but lists no CPU device here) or ``absent``."""
    if OPENVINO in ort.get_available_providers():
        return "usable"
    try:
        import onnxruntime_ep_openvino  # noqa: F401
    except ImportError:
        return "absent"
    resolve_providers(["openvino"], threads=1)  # registers the plugin
    devices = [d for d in ort.get_ep_devices() if d.ep_name == OPENVINO]
    return "usable" if devices else "no_device"


def test_syntax_aliases_and_canonical_text():
    assert parse_provider("cpu") == ProviderSpec(CPU)
    spec = parse_provider(" openvino:precision=BF16, threads=3 ")
    assert spec == ProviderSpec(OPENVINO, (("precision", "bf16"), ("threads", "3")))
    assert str(spec) == "OpenVINOExecutionProvider:precision=bf16,threads=3"
    assert parse_provider(str(spec)) == spec
    assert parse_provider("OpenVINOExecutionProvider:precision=f32").option("precision") == "fp32"
    assert parse_provider("trt:precision=fp16,device_id=1").options == (("precision", "fp16"), ("device_id", "1"))
    # Any provider onnxruntime knows is accepted by its full name (without options).
    assert parse_provider("XnnpackExecutionProvider").name == "XnnpackExecutionProvider"
    assert [s.name for s in parse_providers("cuda")] == ["CUDAExecutionProvider"]


@pytest.mark.parametrize(
    "text, message",
    [
        ("OpenVinoProvider", "unknown name 'OpenVinoProvider'"),
        ("openvino:precision=fp16", "precision must be one of fp32, bf16"),
        ("openvino:speed=max", "unknown option 'speed' (OpenVINOExecutionProvider takes precision, threads)"),
        ("cpu:threads=2", "CPUExecutionProvider takes no options"),
        ("openvino:threads=0", "threads must be at least 1"),
        ("openvino:threads=two", "threads must be a non-negative integer"),
        ("openvino:precision", "is not KEY=VALUE"),
    ],
)
def test_bad_entries_are_one_line_errors(tiny, text, message):
    with pytest.raises(ProviderError, match=message.replace("(", r"\(").replace(")", r"\)")) as caught:
        parse_provider(text)
    assert "\n" not in str(caught.value)
    with pytest.raises(ModelError, match="unknown|must|takes|KEY=VALUE") as caught:
        ConsistencyRunner(tiny, providers=[text], threads=1)
    assert "\n" not in str(caught.value)
    with pytest.raises(ProviderError, match="empty"):
        parse_providers([])


def test_missing_providers_fall_back_to_cpu_with_a_warning(tiny):
    missing = [
        p for p in ("CUDAExecutionProvider", "TensorrtExecutionProvider") if p not in ort.get_available_providers()
    ]
    if not missing:
        pytest.fail("this test needs an onnxruntime without CUDA or TensorRT")
    plan = resolve_providers([missing[0], "cpu"], threads=1)
    assert [s.name for s in plan.specs] == [CPU]
    assert len(plan.warnings) == 1 and missing[0] in plan.warnings[0] and "skipped" in plan.warnings[0]
    runner = ConsistencyRunner(tiny, providers=[missing[0]], threads=1)
    assert runner.provider == CPU and runner.provider_spec == CPU
    assert runner.provider_warnings and missing[0] in runner.provider_warnings[0]
    assert runner.describe()["provider_spec"] == CPU


def test_openvino_runs_when_installed_and_is_skipped_with_the_install_line_otherwise(tiny):
    rah = np.random.default_rng(0).random((16, 16), dtype=np.float32)
    reference = ConsistencyRunner(tiny, threads=1, seed=3).predict(rah).probability
    fp32 = ConsistencyRunner(tiny, providers=["openvino:precision=fp32", "cpu"], threads=1, seed=3)
    bf16 = ConsistencyRunner(tiny, providers=["OpenVINOExecutionProvider:precision=bf16,threads=1"], threads=1, seed=3)
    state = _openvino_state()
    if state == "usable":
        assert fp32.provider == bf16.provider == OPENVINO and not fp32.provider_warnings
        assert bf16.provider_spec == "OpenVINOExecutionProvider:precision=bf16,threads=1"
        np.testing.assert_allclose(fp32.predict(rah).probability, reference, atol=1e-4)
        # bf16 keeps 8 mantissa bits: close to fp32, not equal (measured parity on the test split: README).
        assert np.abs(bf16.predict(rah).probability - reference).max() < 0.2
    else:
        # Not installed: the install line; installed on a CPU the plugin lists no device for (e.g. AMD EPYC): that.
        expected = "lists no OpenVINO CPU device on this CPU" if state == "no_device" else "onnxruntime-ep-openvino"
        for runner in (fp32, bf16):
            assert runner.provider == CPU
            assert any(expected in w for w in runner.provider_warnings), runner.provider_warnings
            np.testing.assert_array_equal(runner.predict(rah).probability, reference)


def test_openvino_bf16_on_a_cpu_without_native_bf16_is_announced(monkeypatch):
    import radar_diffusion_ros.model.providers as providers

    present = _openvino_state() != "absent"  # a provider that is skipped anyway gets no precision note
    for native in (True, False):
        monkeypatch.setattr(providers, "cpu_has_native_bf16", lambda native=native: native)
        warnings = resolve_providers(["openvino:precision=bf16", "cpu"], threads=1).warnings
        announced = [w for w in warnings if "has no native bf16" in w and "runs the model in fp32" in w]
        assert len(announced) == (0 if native or not present else 1), warnings
        assert not [w for w in resolve_providers(["openvino:precision=fp32"], threads=1).warnings if "bf16" in w]


def test_commands_take_providers_and_report_bad_ones_in_one_line(tiny, tmp_path, capsys):
    args = ["benchmark-model", "--model", str(tiny), "--providers", "cpu", "openvino:precision=bf16x"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "precision must be one of fp32, bf16" in err
