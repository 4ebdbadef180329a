"""What the divergence guard costs at the cpu preset: its gradient hook per critic update, and its
state check (every parameter and Adam moment, one sync) per log window. One torch thread.

    python benchmarks/guard_cost.py [--method dcct]
"""

from __future__ import annotations

import argparse
import time

import torch

from dcct.agents.factory import make_agent
from dcct.train.config import preset
from dcct.train.guard import DivergenceGuard


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="dcct")
    args = parser.parse_args()
    torch.set_num_threads(1)
    c = preset("cpu", "reach", args.method)
    agent = make_agent(
        c.spec,
        c.image_size,
        c.crop_size,
        4,
        "cpu",
        sac_config=c.sac,
        encoder_config=c.encoder,
        curl_config=c.curl,
        svea_config=c.svea,
        actor_own_head=bool(c.actor_own_head),
    )
    guard = DivergenceGuard(agent)
    for module in (agent.critic, agent.actor):  # gradients, and Adam moments after one step
        for p in module.parameters():
            p.grad = torch.randn_like(p)
    agent.critic_optimizer.step()
    agent.actor_optimizer.step()
    hook = guard._grad_hook("critic_optimizer")
    started = time.perf_counter()
    for _ in range(20):
        hook(agent.critic_optimizer, (), {})
    hook_ms = (time.perf_counter() - started) / 20 * 1e3
    started = time.perf_counter()
    for _ in range(10):
        guard.check_state("timing")
    state_ms = (time.perf_counter() - started) / 10 * 1e3
    params = sum(p.numel() for p in agent.critic.parameters()) / 1e6
    print(
        f"{args.method} at the cpu preset: critic {params:.2f}M parameters; gradient hook {hook_ms:.2f} ms per critic "
        f"update; state check {state_ms:.1f} ms per log window ({c.log_every} steps)"
    )


if __name__ == "__main__":
    main()
