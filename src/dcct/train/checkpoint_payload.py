"""What a checkpoint's payload may hold, and its digest: tensors, numbers, strings, None and plain
containers only (``torch.load(weights_only=True)`` reads them), NumPy arrays stored as tensors under
``{"__ndarray__": tensor}`` and NumPy scalars as Python numbers (`to_safe`, `from_safe`); the SHA-256
of every key and value (`payload_digest`); the first non-finite tensor (`non_finite`). The file format
around it: `dcct.train.checkpoint`."""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np
import torch

from dcct.errors import DcctError

#: The key of dcct's format marker in a payload (left out of the digest).
META_KEY = "_meta"
NDARRAY_KEY = "__ndarray__"


def _update_digest(h: Any, value: Any) -> None:
    """Feed `value` (what `to_safe` returns) to `h`, tagged by type, in a canonical order."""
    if isinstance(value, torch.Tensor):
        t = value.detach().cpu().contiguous().reshape(-1)
        h.update(f"T{t.dtype}{tuple(value.shape)}".encode())
        h.update(t.view(torch.uint8).numpy().data if t.numel() else b"")
    elif isinstance(value, bool):
        h.update(b"?1" if value else b"?0")
    elif isinstance(value, int):
        h.update(f"I{value};".encode())
    elif isinstance(value, float):
        h.update(f"F{value.hex()};".encode())
    elif isinstance(value, str):
        data = value.encode("utf-8", "surrogatepass")
        h.update(f"S{len(data)};".encode() + data)
    elif isinstance(value, bytes):
        h.update(f"B{len(value)};".encode() + value)
    elif value is None:
        h.update(b"N")
    elif isinstance(value, dict):
        h.update(f"D{len(value)};".encode())
        for key, item in value.items():
            _update_digest(h, key)
            _update_digest(h, item)
    elif isinstance(value, list | tuple):
        h.update(f"{'L' if isinstance(value, list) else 'U'}{len(value)};".encode())
        for item in value:
            _update_digest(h, item)
    else:
        raise DcctError(f"a {type(value).__name__} has no checkpoint digest; store tensors, numbers and containers")


def payload_digest(payload: dict[str, Any]) -> str:
    """The SHA-256 of a checkpoint's payload (without its marker), as hex."""
    h = hashlib.sha256()
    _update_digest(h, {k: v for k, v in payload.items() if k != META_KEY})
    return h.hexdigest()


def non_finite(value: Any, where: str = "") -> str | None:
    """The name of the first floating-point tensor in `value` that holds a NaN or an inf (plain numbers
    may be NaN by design, e.g. the return of an episode not yet finished)."""
    if isinstance(value, torch.Tensor):
        if value.is_floating_point() and value.numel() and not bool(torch.isfinite(value).all()):
            return where or "a tensor"
    elif isinstance(value, dict):
        for key, item in value.items():
            found = non_finite(item, f"{where}.{key}" if where else str(key))
            if found:
                return found
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            found = non_finite(item, f"{where}[{i}]")
            if found:
                return found
    return None


def to_safe(value: Any, where: str = "state") -> Any:
    """`value` with NumPy arrays and scalars turned into tensors and Python numbers, for weights_only."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biufc":
            raise DcctError(f"{where}: an array of dtype {value.dtype} cannot be saved safely; store numbers only")
        array = value if value.flags.writeable and value.flags.c_contiguous else np.ascontiguousarray(value).copy()
        return {NDARRAY_KEY: torch.from_numpy(array)}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, torch.Tensor | str | bytes | int | float | bool) or value is None:
        return value
    if isinstance(value, dict):
        return {k: to_safe(v, f"{where}[{k!r}]") for k, v in value.items()}
    if isinstance(value, list | tuple):
        out = [to_safe(v, f"{where}[{i}]") for i, v in enumerate(value)]
        return out if isinstance(value, list) else tuple(out)
    raise DcctError(
        f"{where}: a {type(value).__name__} cannot be saved safely; store tensors, numbers, strings, lists and dicts"
    )


def from_safe(value: Any) -> Any:
    """Undo `to_safe`: ``{"__ndarray__": tensor}`` becomes a NumPy array again."""
    if isinstance(value, dict):
        if len(value) == 1 and NDARRAY_KEY in value:
            return value[NDARRAY_KEY].cpu().numpy()
        return {k: from_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_safe(v) for v in value]
    if isinstance(value, tuple):
        return tuple(from_safe(v) for v in value)
    return value
