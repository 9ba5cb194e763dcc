"""onnxruntime execution providers: the one parser of the ``execution_providers`` settings.

Each entry is ``NAME[:KEY=VALUE[,KEY=VALUE...]]``, e.g. ``CPUExecutionProvider``,
``OpenVINOExecutionProvider:precision=bf16,threads=2`` or the alias ``openvino:precision=bf16``;
a list is an order of preference. The same strings serve the node's ``execution_providers``
parameter and the ``--providers`` option of ``evaluate``, ``process`` and the benchmarks.

* A name onnxruntime does not know, or an option the provider does not take, is an error
  (:class:`ProviderError`, one line).
* A known provider that this onnxruntime build lacks is skipped with a warning (one line in
  :attr:`ProviderPlan.warnings`); the CPU provider is appended when the list lacks it, so the model
  runs.
* OpenVINO comes either from the ``onnxruntime-openvino`` build (the provider is built in) or from
  the ``onnxruntime-ep-openvino`` plugin next to the plain ``onnxruntime`` wheel, registered here
  on first use. Its options: ``precision`` (``fp32``, the default, or ``bf16``: OpenVINO's CPU
  ``INFERENCE_PRECISION_HINT``) and ``threads`` (default: the runner's ``threads``). It runs on the
  OpenVINO CPU device.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from ..hardware import cpu_has_native_bf16, cpu_model

CPU = "CPUExecutionProvider"
CUDA = "CUDAExecutionProvider"
TENSORRT = "TensorrtExecutionProvider"
OPENVINO = "OpenVINOExecutionProvider"
PROVIDER_ALIASES = {
    "tensorrt": TENSORRT,
    "trt": TENSORRT,
    "cuda": CUDA,
    "cpu": CPU,
    "openvino": OPENVINO,
    "ov": OPENVINO,
}
PRECISIONS = {OPENVINO: ("fp32", "bf16"), TENSORRT: ("fp32", "fp16")}
# provider -> option -> "int" or the allowed values
PROVIDER_OPTIONS: dict[str, dict[str, object]] = {
    CPU: {},
    CUDA: {"device_id": "int"},
    TENSORRT: {"device_id": "int", "precision": PRECISIONS[TENSORRT]},
    OPENVINO: {"precision": PRECISIONS[OPENVINO], "threads": "int"},
}
OPENVINO_PLUGIN = "onnxruntime_ep_openvino"
PROVIDERS_HELP = (
    "onnxruntime execution providers in order of preference, each NAME[:KEY=VALUE,...], e.g. "
    "'OpenVINOExecutionProvider:precision=bf16' (options: OpenVINO precision=fp32|bf16, threads=N; "
    "TensorRT precision=fp32|fp16, device_id=N; CUDA device_id=N); unavailable ones are skipped "
    "with a warning, CPUExecutionProvider is the last resort"
)
_registered_plugins: set[str] = set()


class ProviderError(ValueError):
    """An execution provider entry that cannot be understood; the message is one line."""


@dataclass(frozen=True)
class ProviderSpec:
    name: str
    options: tuple[tuple[str, str], ...] = ()

    def option(self, key: str, default=None):
        return dict(self.options).get(key, default)

    def __str__(self) -> str:
        return self.name + (":" + ",".join(f"{k}={v}" for k, v in self.options) if self.options else "")


def known_providers() -> list[str]:
    import onnxruntime as ort

    return sorted(set(ort.get_all_providers()) | set(PROVIDER_OPTIONS))


def parse_provider(text) -> ProviderSpec:
    """``NAME[:KEY=VALUE,...]`` -> :class:`ProviderSpec` with the full provider name; one-line errors."""
    if isinstance(text, ProviderSpec):
        return text
    raw = str(text).strip()
    name_part, _, option_part = raw.partition(":")
    name = PROVIDER_ALIASES.get(name_part.strip().lower(), name_part.strip())
    known = known_providers()
    if name not in known:
        aliases = ", ".join(sorted(PROVIDER_ALIASES))
        raise ProviderError(
            f"execution provider {raw!r}: unknown name {name_part.strip()!r} (aliases: {aliases}; or one of {', '.join(known)})"
        )
    allowed = PROVIDER_OPTIONS.get(name, {})
    options: dict[str, str] = {}
    for item in filter(None, (part.strip() for part in option_part.split(","))):
        key, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not key or not value:
            raise ProviderError(f"execution provider {raw!r}: option {item!r} is not KEY=VALUE")
        if key not in allowed:
            takes = f"takes {', '.join(sorted(allowed))}" if allowed else "takes no options"
            raise ProviderError(f"execution provider {raw!r}: unknown option {key!r} ({name} {takes})")
        kind = allowed[key]
        if kind == "int":
            if not value.isdigit():
                raise ProviderError(f"execution provider {raw!r}: {key} must be a non-negative integer, got {value!r}")
            if key == "threads" and int(value) < 1:
                raise ProviderError(f"execution provider {raw!r}: threads must be at least 1")
        else:
            value = value.lower()
            if key == "precision" and value in ("f32", "float32"):
                value = "fp32"
            if value not in kind:
                raise ProviderError(
                    f"execution provider {raw!r}: {key} must be one of {', '.join(kind)}, got {value!r}"
                )
        options[key] = value
    return ProviderSpec(name, tuple(options.items()))


def parse_providers(requested) -> list[ProviderSpec]:
    if isinstance(requested, (str, ProviderSpec)):
        requested = [requested]
    specs = [parse_provider(entry) for entry in requested]
    if not specs:
        raise ProviderError("execution providers: the list is empty (use CPUExecutionProvider)")
    return specs


def _register_plugin(name: str) -> str | None:
    """Register the onnxruntime plugin that provides ``name``; a warning line when it cannot."""
    if name != OPENVINO or name in _registered_plugins:
        return None
    import onnxruntime as ort

    try:
        import onnxruntime_ep_openvino as plugin
    except ImportError:
        return None
    try:
        ort.register_execution_provider_library("openvino", plugin.get_library_path())
    except (AttributeError, FileNotFoundError, RuntimeError, OSError) as exc:
        return f"{name}: the {OPENVINO_PLUGIN} plugin does not register with onnxruntime {ort.__version__} ({str(exc).strip()[:160]})"
    _registered_plugins.add(name)
    return None


def _ort_options(spec: ProviderSpec, threads: int, plugin: bool) -> dict[str, str]:
    if spec.name == OPENVINO:
        hint = {"fp32": "f32", "bf16": "bf16"}[spec.option("precision", "fp32")]
        count = str(spec.option("threads", max(1, int(threads or 1))))
        config = {
            "load_config": json.dumps({"CPU": {"INFERENCE_PRECISION_HINT": hint, "INFERENCE_NUM_THREADS": count}})
        }
        # The plugin takes the device from the session's EP device and ignores the build's own keys.
        return config if plugin else {"device_type": "CPU", "num_of_threads": count, **config}
    if spec.name == CUDA:
        return {"device_id": spec.option("device_id", "0")}
    if spec.name == TENSORRT:
        return {
            "device_id": spec.option("device_id", "0"),
            "trt_fp16_enable": "True" if spec.option("precision") == "fp16" else "False",
        }
    return {}


@dataclass
class ProviderPlan:
    """What a session is created with: the available requested providers in order (CPU among them)."""

    specs: list[ProviderSpec]
    ort_options: list[dict[str, str]]
    warnings: list[str] = field(default_factory=list)
    plugin: str | None = None  # a provider that only a registered plugin offers (session via its devices)

    @property
    def first(self) -> ProviderSpec:
        return self.specs[0]


def resolve_providers(requested, threads: int = 2) -> ProviderPlan:
    """The requested providers this onnxruntime has, in the requested order, with their onnxruntime options.

    The CPU provider is appended when the list lacks it, so a session can always be made.
    """
    import onnxruntime as ort

    specs, warnings = [], []
    built_in = set(ort.get_available_providers())
    for spec in parse_providers(requested):
        if spec.name in (s.name for s in specs):
            continue
        if spec.name not in built_in and spec.name not in _registered_plugins:
            problem = _register_plugin(spec.name)
            if problem:
                warnings.append(problem)
        if spec.name in built_in or spec.name in _registered_plugins:
            specs.append(spec)
        else:
            hint = (
                " (pip install onnxruntime-ep-openvino, or the onnxruntime-openvino build instead of onnxruntime)"
                if spec.name == OPENVINO
                else ""
            )
            warnings.append(f"{spec}: not in this onnxruntime {ort.__version__} build; skipped{hint}")
    for spec in specs:
        if spec.name == OPENVINO and spec.option("precision") == "bf16" and not cpu_has_native_bf16():
            warnings.append(
                f"{spec}: this CPU ({cpu_model()}) has no native bf16 (AVX512-BF16 or AMX); OpenVINO runs the model in fp32"
            )
    if CPU not in (s.name for s in specs):
        specs.append(ProviderSpec(CPU))
    # A plugin provider is added through its devices, as the first choice with the CPU provider only.
    plugin = specs[0].name if specs[0].name in _registered_plugins else None
    keep = [s for s in specs if s.name == CPU or s.name == plugin or (not plugin and s.name not in _registered_plugins)]
    dropped = [str(s) for s in specs if s not in keep]
    if dropped:
        reason = (
            f"{plugin} comes from a plugin and runs with the CPU provider only"
            if plugin
            else "a plugin provider is used only as the first choice"
        )
        warnings.append(f"{', '.join(dropped)}: skipped ({reason})")
    specs = keep
    return ProviderPlan(specs, [_ort_options(s, threads, s.name == plugin) for s in specs], warnings, plugin)


def create_session(path: str, options, plan: ProviderPlan):
    """An ``onnxruntime.InferenceSession`` with the plan's providers; adds a warning if the first was not used."""
    import onnxruntime as ort

    if plan.plugin:
        devices = [
            d
            for d in ort.get_ep_devices()
            if d.ep_name == plan.plugin
            and d.ep_metadata.get("ov_device", "CPU") == "CPU"
            and "ov_meta_device" not in d.ep_metadata
        ]
        if devices:
            options.add_provider_for_devices(devices[:1], plan.ort_options[0])
            session = ort.InferenceSession(path, options)
        else:
            plan.warnings.append(
                f"{plan.first}: the {OPENVINO_PLUGIN} plugin lists no OpenVINO CPU device on this CPU ({cpu_model()}); "
                "skipped (the onnxruntime-openvino build runs OpenVINO on other x86-64 CPUs too)"
            )
            plan.specs, plan.ort_options = plan.specs[-1:], plan.ort_options[-1:]
            session = ort.InferenceSession(path, options, providers=[CPU])
    else:
        session = ort.InferenceSession(
            path, options, providers=[(s.name, o) for s, o in zip(plan.specs, plan.ort_options, strict=True)]
        )
    used = session.get_providers()[0]
    if used != plan.first.name:
        plan.warnings.append(f"{plan.first}: onnxruntime did not start it (using {used})")
        plan.specs = [s for s in plan.specs if s.name == used] or [ProviderSpec(used)]
    return session


__all__ = [
    "PROVIDERS_HELP",
    "ProviderError",
    "ProviderPlan",
    "ProviderSpec",
    "create_session",
    "parse_provider",
    "parse_providers",
    "resolve_providers",
]
