"""Torch models back from exported ONNX files: fine-tune a shipped model on new data.

``export_model`` writes the U-Net's weights as ONNX initializers under their torch names
(``model.net.<name>``), except the group norms' scale and shift: the exporter decomposes
``GroupNorm`` into ``InstanceNormalization`` followed by ``Mul`` and ``Add`` with anonymous
constants. Those are recovered from the node names, which carry the module path
(``/model/net/down.0/down.0.0/in_norm/Mul``). The rebuilt model is checked against onnxruntime
(:func:`export.parity_error`, at most :data:`export.PARITY_TOLERANCE`), so a graph this reader
does not understand is refused rather than loaded wrong.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .consistency import ConsistencyFunction
from .edm import DiffusionConfig, EDMDenoiser
from .runner import METADATA_KEY
from .unet import UNet, UNetConfig

PREFIX = "model.net."
SCOPE = "/model/net/"


class OnnxWeightsError(ValueError):
    """An ONNX file whose weights cannot be turned back into the package's torch model (one line)."""


def _norm_scope(name: str) -> str:
    """The ONNX node scope of the group norm module ``name`` (``down.0.0.in_norm`` -> ``.../down.0.0/in_norm``)."""
    parent, _, attribute = name.rpartition(".")
    return f"/{parent}/{attribute}" if parent else f"{SCOPE}{attribute}"


def _group_norm_constants(graph, anonymous: dict[str, np.ndarray], norms: list[str]) -> dict[str, np.ndarray]:
    found: dict[str, np.ndarray] = {}
    for node in graph.node:
        if node.op_type not in ("Mul", "Add"):
            continue
        constants = [x for x in node.input if x in anonymous]
        if len(constants) != 1 or not node.output:
            continue
        scope = node.output[0].rsplit("/", 1)[0]
        owners = [n for n in norms if scope.endswith(_norm_scope(n))]
        if len(owners) != 1:
            continue
        key = f"{owners[0]}.{'weight' if node.op_type == 'Mul' else 'bias'}"
        if key in found:
            raise OnnxWeightsError(f"two constants for {key}")
        found[key] = anonymous[constants[0]].reshape(-1)
    return found


def _load(path: str | Path):
    """The ONNX proto and its package metadata (dict); one-line errors."""
    import onnx

    try:
        proto = onnx.load(str(path))
    except FileNotFoundError:
        raise OnnxWeightsError(f"{path}: not found") from None
    except Exception as exc:
        raise OnnxWeightsError(f"{path}: not an ONNX model ({type(exc).__name__})") from None
    props = {p.key: p.value for p in proto.metadata_props}
    if METADATA_KEY not in props:
        raise OnnxWeightsError(f"{path}: no {METADATA_KEY} metadata (not exported by this package)")
    return proto, json.loads(props[METADATA_KEY])


def model_from_onnx(path: str | Path) -> tuple[EDMDenoiser | ConsistencyFunction, dict]:
    """The torch model of an ONNX file written by ``export_model``, and its metadata; parity-checked."""
    from onnx import numpy_helper

    from .export import PARITY_TOLERANCE, parity_error

    proto, metadata = _load(path)
    try:
        net = UNet(UNetConfig.from_dict(metadata["net"]))
        diffusion = DiffusionConfig(
            **{k: metadata[k] for k in ("sigma_min", "sigma_max", "sigma_data", "rho") if k in metadata}
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise OnnxWeightsError(f"{path}: metadata does not describe a U-Net ({exc})") from None
    initializers = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    anonymous = {k: v for k, v in initializers.items() if not k.startswith(PREFIX)}
    norms = [name for name, module in net.named_modules() if isinstance(module, nn.GroupNorm)]
    recovered = _group_norm_constants(proto.graph, anonymous, norms)
    state = {}
    for key, tensor in net.state_dict().items():
        value = initializers.get(PREFIX + key, recovered.get(key))
        if value is None:
            raise OnnxWeightsError(f"{path}: no weights for {key}")
        if value.size != tensor.numel():
            raise OnnxWeightsError(f"{path}: {key} has {value.size} values, the model needs {tensor.numel()}")
        state[key] = torch.from_numpy(np.array(value, dtype=np.float32).reshape(tensor.shape))
    net.load_state_dict(state)
    kind = metadata.get("kind")
    if kind not in ("edm", "consistency"):
        raise OnnxWeightsError(f"{path}: unknown model kind {kind!r}")
    model = (EDMDenoiser if kind == "edm" else ConsistencyFunction)(net, diffusion).eval()
    grid = metadata["grid"]
    error = parity_error(model, str(path), (grid["num_range_bins"], grid["num_azimuth_bins"]))
    if error > PARITY_TOLERANCE:
        raise OnnxWeightsError(
            f"{path}: the rebuilt torch model differs from the ONNX graph by {error:.2e} (> {PARITY_TOLERANCE})"
        )
    return model.requires_grad_(False), metadata
