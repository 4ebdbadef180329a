"""Bounds on the numbers a user may give: checked where a config is built, with the bound in the message.

The bounds keep a typo from allocating terabytes or running forever; each is far above any setting
dcct's presets or the paper use.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from dcct.errors import DcctError

#: Seeds go to NumPy's and torch's generators, which take 0 <= seed < 2**32.
SEED_LIMIT = 2**32
#: Network widths and depths: a width of 8192 is a 64M-parameter square layer already.
SIZE_LIMITS: Mapping[str, int] = {
    "hidden_dim": 8192,
    "feature_dim": 8192,
    "embed_dim": 2048,
    "depth": 48,
    "num_heads": 64,
    "patch_size": 256,
    "tokenizer_layers": 16,
    "tokenizer_filters": 1024,
    "cnn_filters": 1024,
    "ferm_cnn_layers": 32,
    "svea_cnn_layers": 32,
    "batch_size": 65536,
}


def check_seed(value: object, name: str = "--seed") -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < SEED_LIMIT:
        raise DcctError(f"{name} must be a whole number in 0..{SEED_LIMIT - 1} (2**32 - 1), got {value!r}")


def check_learning_rate(value: object, name: str, zero_means: str | None = None) -> None:
    """A finite learning rate above 0, or exactly 0 where `zero_means` says what 0 does."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        bad = True
    else:
        bad = value < 0 or (value == 0 and not zero_means)
    if bad:
        bound = f">= 0 (0 {zero_means})" if zero_means else "> 0"
        raise DcctError(f"{name} must be a finite number {bound} (e.g. 1e-3), got {value!r}")


def check_sizes(section: str, values: Mapping[str, object]) -> None:
    """Each of `values` (by field name, from `SIZE_LIMITS`) is a whole number in 1..its bound."""
    for name, value in values.items():
        bound = SIZE_LIMITS[name]
        if value is None:
            continue
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= bound:
            raise DcctError(f"{section}.{name} must be a whole number in 1..{bound}, got {value!r}")
