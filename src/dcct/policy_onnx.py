"""The ONNX form of a deployable policy (optional: `pip install 'dcct[onnx]'`).

One graph takes each view as a uint8 (B, C, H, W) input named after the view and returns
``action``, float32 (B, 4): the centre crop, the encoder and the actor's mean action, in fp32.
The policy metadata (`dcct.policy_format.policy_metadata`) is stored as JSON in ``metadata_props``.
"""

from __future__ import annotations

import json
import logging
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from dcct.errors import DcctError
from dcct.policy_format import METADATA_KEY, check_metadata, check_observation

OPSET = 18


def _need(module: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise DcctError(f"ONNX policies need {module}; pip install 'dcct[onnx]', or use a .safetensors file") from None


class _ActingGraph(nn.Module):
    def __init__(self, encoder: nn.Module, trunk: nn.Module, views: tuple[str, ...], image_size: int, crop: int):
        super().__init__()
        self.encoder, self.trunk, self.views = encoder, trunk, views
        self.top = (image_size - crop) // 2
        self.crop = crop

    def forward(self, *images: Tensor) -> Tensor:
        t, c = self.top, self.crop
        obs = {v: x[:, :, t : t + c, t : t + c] for v, x in zip(self.views, images, strict=True)}
        mu, _ = self.trunk(self.encoder(obs)).chunk(2, dim=-1)
        return torch.tanh(mu)


def write_onnx(agent: Any, meta: dict[str, Any], path: Path) -> None:
    onnx = _need("onnx")
    _need("onnxscript")
    views = tuple(meta["views"])
    graph = _ActingGraph(agent.acting_encoder(), agent.actor.trunk, views, meta["image_size"], meta["crop_size"]).eval()
    size = meta["image_size"]
    from dcct.views import VIEW_CHANNELS

    example = tuple(torch.zeros(1, VIEW_CHANNELS[v], size, size, dtype=torch.uint8) for v in views)
    batch = torch.export.Dim("batch", min=1, max=4096)
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)  # e.g. "torchvision is not installed", irrelevant here
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the exporter's notes on axis names are not the user's business
            program = torch.onnx.export(
                graph,
                example,
                input_names=list(views),
                output_names=["action"],
                opset_version=OPSET,
                dynamic_shapes=(tuple({0: batch} for _ in views),),
                dynamo=True,
                verbose=False,
            )
    except Exception as exc:  # the exporter raises many types; the method's graph did not convert
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DcctError(
            f"ONNX export of method {meta['method']} failed ({first}); export .safetensors instead"
        ) from None
    if program is None:
        raise DcctError(f"ONNX export of method {meta['method']} gave no program; export .safetensors instead")
    model = program.model_proto
    entry = model.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, json.dumps(meta)
    onnx.save(model, str(path))


class OnnxPolicy:
    """`policy(obs) -> action` through onnxruntime; the same interface as `dcct.policy_file.Policy`."""

    def __init__(self, session: Any, meta: dict[str, Any]):
        self.session, self.meta = session, meta
        self.views: tuple[str, ...] = tuple(meta["views"])
        self.image_size: int = int(meta["image_size"])
        self.crop_size: int = int(meta["crop_size"])
        self.action_low = np.asarray(meta["action_low"], np.float32)
        self.action_high = np.asarray(meta["action_high"], np.float32)

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        arrays, single = check_observation(obs, self.views, self.image_size)
        feed = {v: np.ascontiguousarray(a[None] if single else a) for v, a in arrays.items()}
        (action,) = self.session.run(["action"], feed)
        actions = np.asarray(action, dtype=np.float32)
        return actions[0] if single else actions

    def act(self, obs: Mapping[str, Any], eval_mode: bool = True) -> np.ndarray:
        return self(obs)


def load_onnx(path: Path) -> OnnxPolicy:
    onnx = _need("onnx")
    ort = _need("onnxruntime")
    try:
        model = onnx.load(str(path))
        session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnx and onnxruntime raise their own types for damaged files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DcctError(f"{path} is unreadable, truncated or not an ONNX model ({first}); export it again") from None
    raw = {p.key: p.value for p in model.metadata_props}.get(METADATA_KEY)
    try:
        meta = json.loads(raw) if raw is not None else None
    except json.JSONDecodeError:
        meta = None
    meta = check_metadata(meta, path)
    from onnx import numpy_helper

    for weight in model.graph.initializer:
        array = numpy_helper.to_array(weight)
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            raise DcctError(
                f"{path}: its weight {weight.name} holds NaN or infinite values, so it cannot act; export it again"
            )
    return OnnxPolicy(session, meta)
