"""What every kind of agent computes: its initial weights and its first updates on a fixed buffer,
for each method and each lever that changes the agent. `tests/agents/test_agent_golden.py` checks
them against `golden_agents.json`, so that a change to how agents are assembled changes no number;
`python tests/agents/agent_cases.py` records them again (only when a change is meant to change
them). Nothing is rendered: the buffer holds random frames, so the numbers depend on torch alone."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dcct.train.build import build_run
from dcct.train.config import preset
from dcct.train.guard import float_tensors

GOLDEN = Path(__file__).with_name("golden_agents.json")
UPDATES = 3
#: Small networks and batches, so that every case builds and updates in well under a second.
SMALL = {
    "sac.hidden_dim": 32,
    "sac.batch_size": 8,
    "demo_fraction": None,
    "encoder.cnn_filters": 8,
    "encoder.transformer.embed_dim": 16,
    "encoder.transformer.depth": 1,
    "encoder.transformer.num_heads": 2,
    "encoder.svea_vit.embed_dim": 16,
    "encoder.svea_vit.depth": 1,
    "encoder.svea_vit.num_heads": 2,
    "ibrl.bc_iterations": 1,
}
CASES: dict[str, tuple[str, dict[str, Any]]] = {
    **{m: (m, {}) for m in ("dcct", "dcct-2view", "ferm", "svea-cnn", "svea-vit", "patch16", "cnn-only")},
    "state-sac": ("state-sac", {"her.ratio": 0.8}),
    "dcct/own-head-off": ("dcct", {"actor_own_head": False}),
    "dcct/strong-overlay": ("dcct", {"svea.strong": "overlay"}),
    "ferm/ibrl": ("ferm", {"ibrl.enabled": True}),
    "ferm/curl-during-rl": ("ferm", {"curl.during_rl": True}),
    "ferm/asym": ("ferm", {"privileged.critic": True, "her.ratio": 0.8}),
    "dcct/asym-allrows-aux-distill-demo4": (
        "dcct",
        {
            "privileged.critic": True,
            "her.ratio": 0.8,
            "privileged.actor_rows": "all",
            "privileged.aux_weight": 0.5,
            "privileged.distill_weight": 1.0,
            "privileged.actor_demo_rows": 4,
        },
    ),
}


def _frame(buffer: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    out = {}
    for view, shape in buffer.obs_shapes.items():
        dtype = buffer.obs_dtypes[view]
        if dtype == np.uint8:
            out[view] = rng.integers(0, 256, shape, dtype=np.uint8)
        else:
            out[view] = rng.normal(0.0, 1.0, shape).astype(dtype)
    return out


def fingerprint(case: str) -> dict[str, Any]:
    """The case's agent: each float tensor's sum and sum of squares at the start and after
    `UPDATES` updates, and each update's metrics."""
    method, overrides = CASES[case]
    config = preset("cpu", "push", method).with_overrides({**SMALL, **overrides})
    parts = build_run(config)
    agent, buffer = parts.agent, parts.buffer
    rng = np.random.default_rng(0)
    start = _sums(agent)
    obs = _frame(buffer, rng)
    for t in range(40):
        next_obs = _frame(buffer, rng)
        action = rng.uniform(-1, 1, 4).astype(np.float32)
        buffer.add(obs, action, float(-(t % 3 != 0)), next_obs, False, t % 20 == 19)
        obs = next_obs
    ibrl = getattr(agent, "ibrl", None)
    if ibrl is not None:  # a step of IBRL's BC actor, frozen, so that it proposes in the updates
        batch = buffer.sample(config.sac.batch_size)
        ibrl.train_step(agent.augment({v: batch.obs[v] for v in agent.views}), batch.action)
        ibrl.freeze()
    updates = [agent.update(buffer.sample(config.sac.batch_size), step) for step in range(UPDATES)]
    metrics = [{name: _rounded(value) for name, value in m.items()} for m in updates]
    return {"start": start, "after": _sums(agent), "metrics": metrics}


def _sums(agent: Any) -> list[list[float]]:
    with torch.no_grad():
        tensors = float_tensors(agent.state_dict())
        return [[_rounded(t.double().sum()), _rounded(t.double().square().sum())] for t in tensors]


def _rounded(value: Any) -> float:
    return float(f"{float(value):.10g}")


def record() -> dict[str, Any]:
    return {case: fingerprint(case) for case in CASES}


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(record(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
