"""The configs users make: every preset, task and method, alone and with each lever on, as the
command line gives them. `tests/train/test_config_golden.py` checks that they resolve to the
values recorded in `golden_configs.json`; `python tests/train/config_cases.py` records them again
(only when a change is meant to change a config, and the diff says which)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any

from dcct.commands import parse_overrides
from dcct.errors import DcctError
from dcct.methods import ALL_METHODS, ORACLES
from dcct.registry import PRESETS, TABLE1_TASKS
from dcct.train.config import leaves, resolve_config

GOLDEN = Path(__file__).with_name("golden_configs.json")

#: Each lever as the docs' commands turn it on, for pixel methods (the oracle has its own list).
PIXEL_LEVERS = {
    "asym": "--privileged-critic true --her-ratio 0.8 --sac.discount 0.95 --sac.alpha-lr 0 "
    "--sac.init-temperature 0.05 --sac.hidden-dim 256",
    "asym-new": "--privileged-critic true --her-ratio 0.8 --multisample 0 --privileged-actor-demo-rows 8",
    "asym-allrows-aux-distill": "--privileged-critic true --privileged-actor-rows all "
    "--privileged-aux-weight 0.5 --privileged-distill-weight 1",
    "asym-no-strong": "--privileged-critic true --her-ratio 0.8 --svea.strong none",
    "hindsight": "--hindsight-rerender true --hindsight-strategy future --hindsight-copies 4 --hindsight-min-move 0.05",
    "expert-reset": "--expert-reset-share 0.3 --expert-reset-until 0.8 --expert-reset-max-steps 10",
    "bc-pretrain": "--bc-pretrain-iterations 200 --init-random-steps 0",
    "ibrl": "--ibrl.enabled true",
    "strong": "--svea.strong conv",
    "marker": "--goal-marker visible",
}
STATE_LEVERS = {
    "her": "--her-ratio 0.5",
    "expert-reset": "--expert-reset-share 0.3",
    "bc-pretrain": "--bc-pretrain-iterations 200",
}


def flag_name(dotted: str) -> str:
    """A field's name with its parts joined by '-', as its flag spells it."""
    return dotted.replace(".", "-").replace("_", "-")


def flat_values(tree: dict[str, Any]) -> dict[str, Any]:
    """A config dict's leaves by flag name."""
    return {flag_name(k): list(v) if isinstance(v, tuple) else v for k, v in leaves(tree).items()}


def cases() -> dict[str, str]:
    """Case name -> the command line's config flags."""
    out: dict[str, str] = {}
    for preset in PRESETS:
        for task in TABLE1_TASKS:
            for method in ALL_METHODS:
                base = f"--preset {preset} --task {task} --method {method}"
                out[f"{preset}/{task}/{method}"] = base
                levers = STATE_LEVERS if method in ORACLES else PIXEL_LEVERS
                for lever, flags in levers.items():
                    out[f"{preset}/{task}/{method}/{lever}"] = f"{base} {flags}"
    return out


def resolved(flags: str) -> dict[str, Any]:
    """The config `flags` give, by flag name, or the error that refuses them ({"error": line})."""
    overrides = parse_overrides(shlex.split(flags))
    preset = str(overrides.pop("preset"))
    try:
        return flat_values(resolve_config(preset, None, overrides).to_dict())
    except DcctError as exc:
        return {"error": str(exc)}


def record() -> dict[str, Any]:
    """The first case's whole config, and every other case's differences from it."""
    named = cases()
    first, *rest = named
    base = resolved(named[first])
    changed = {}
    for name in rest:
        values = resolved(named[name])
        changed[name] = values if "error" in values else {k: v for k, v in values.items() if v != base[k]}
    return {"base_case": first, "base": base, "cases": changed}


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(record(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
