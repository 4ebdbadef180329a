"""How often an IBRL run's target critic takes the BC actor's proposal, read from its checkpoint.

    python benchmarks/ibrl_use.py RUN_DIR [--batches 20] [--out FILE]

IBRL (`--ibrl.enabled true`) lets the target critic pick between the RL actor's action and the
frozen BC actor's, when acting and in the Bellman target. If the critic never rates the BC action
higher, IBRL is plain SAC with a BC warm-up. This loads the run's checkpoint (agent and replay
buffer), samples `--batches` batches as training does, and reports on those rows:
- the share of Bellman targets that bootstrap from the BC proposal (what train.csv's
  `ibrl_bc_share` logs for runs made since that column exists), on demo rows and online rows apart;
- the share of the batch's observations, centre-cropped as when acting, on which the policy would
  act with the BC proposal (RL actor's mean, as in evaluation, against BC's action);
- how far the two proposals lie apart (mean L2 distance in the [-1, 1]^4 action box);
- with `--episodes N`, the success of the BC actor alone and of the IBRL policy (the critic
  picking) on the same N episodes, the validation episodes by default, so nothing here looks at
  the test episodes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from _machine import portable_run, write_results
from dcct.agents.ibrl import take_higher
from dcct.agents.sac import SACAgent
from dcct.errors import DcctError
from dcct.train.build import build_policy
from dcct.train.checkpoint import load_latest
from dcct.train.config import config_from_dict
from dcct.train.evaluate import evaluate
from dcct.train.policy import checkpoint_path

VALIDATION_SEED_BASE = 2_500_000_000


class BCAlone:
    """The IBRL agent's frozen BC actor acting on its own, for `evaluate`."""

    def __init__(self, agent: SACAgent):
        self.agent = agent

    def act(self, obs: dict[str, np.ndarray], eval_mode: bool) -> np.ndarray:
        return self.agent.imitation_action(obs)


def share(mask: torch.Tensor) -> float | None:
    return float(mask.float().mean()) if mask.numel() else None


def rate(value: float | None) -> str:
    return "none sampled" if value is None else f"{value:.3f}"


@torch.no_grad()
def ibrl_use(run: Path, batches: int, episodes: int = 0, seed_base: int = VALIDATION_SEED_BASE) -> dict:
    state, path = load_latest(checkpoint_path(run))  # read once: a pixel run's replay is a GB or more
    config = config_from_dict(json.loads(state["config"]))
    agent, wiring = build_policy(config, "cpu")
    if not isinstance(agent, SACAgent) or agent.ibrl is None:
        raise DcctError(f"{path} is not an IBRL run; pass the run directory of an --ibrl.enabled run")
    agent.load_state_dict(state["agent"])
    if not agent.ibrl.frozen:
        raise DcctError(f"{path} was saved before its BC actor was frozen; resume the run past its BC phase first")
    buffer = wiring.make_buffer(torch.device("cpu"), np.random.SeedSequence(0))
    buffer.load_state_dict(state["buffer"])
    state_step = state["counters"]["step"]
    del state
    torch.manual_seed(0)
    target_bc, demo_rows, act_bc, distance = [], [], [], []
    for _ in range(batches):
        batch = buffer.sample(config.sac.batch_size)
        _, taken = agent._target_q(agent.augment(batch.next_obs), batch.reward, batch.discount)
        assert taken is not None
        target_bc.append(taken[:, 0])
        demo_rows.append(batch.is_demo)
        view = agent.acting_view({v: batch.obs[v] for v in agent.views})
        rl = agent.actor(agent.actor_features(view)).mean
        bc = agent.ibrl.propose(view)
        features = agent.encode(agent.critic_target.encoder, view)
        q_rl, q_bc = (torch.min(*agent.critic_target.q(features, a)) for a in (rl, bc))
        act_bc.append(take_higher(q_rl, q_bc)[:, 0])
        distance.append((rl - bc).norm(dim=-1))
    taken_all, demo = torch.cat(target_bc), torch.cat(demo_rows)
    policies = {}
    if episodes:
        env = wiring.make_eval_env()
        try:
            for name, policy in (("bc_alone", BCAlone(agent)), ("ibrl", agent)):
                result = evaluate(policy, env, episodes, seed_base=seed_base)
                policies[name] = {"success_last": result.success_last, "success_any": result.success_any}
        finally:
            env.close()
    return {
        "run": run.name,
        "task": config.task,
        "method": config.method,
        "step": int(state_step),
        "rows": int(taken_all.numel()),
        "target_bc_share": share(taken_all),
        "target_bc_share_demo_rows": share(taken_all[demo]),
        "target_bc_share_online_rows": share(taken_all[~demo]),
        "act_bc_share": share(torch.cat(act_bc)),
        "mean_action_distance": float(torch.cat(distance).mean()),
        **({"episodes": episodes, "seed_base": seed_base, "success": policies} if episodes else {}),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--batches", type=int, default=20, help="batches of the run's batch size to sample")
    parser.add_argument("--episodes", type=int, default=0, help="also evaluate BC alone and IBRL on this many episodes")
    parser.add_argument("--seed-base", type=int, default=VALIDATION_SEED_BASE, help="the episodes' first seed")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 beside other runs)")
    parser.add_argument("--out", default=None, help="also write the results as JSON here")
    args = parser.parse_args()
    if args.batches < 1 or args.episodes < 0:
        raise SystemExit(f"--batches must be at least 1 and --episodes 0 or more; got {args.batches}, {args.episodes}")
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    row = ibrl_use(args.run, args.batches, args.episodes, args.seed_base)
    print(
        f"{row['run']} at {row['step']} steps, {row['rows']} rows: targets from BC {row['target_bc_share']:.3f} "
        f"(demo rows {rate(row['target_bc_share_demo_rows'])}, online {rate(row['target_bc_share_online_rows'])}), "
        f"acting with BC {row['act_bc_share']:.3f}, proposals {row['mean_action_distance']:.3f} apart",
        flush=True,
    )
    for name, rates in row.get("success", {}).items():
        print(f"  {name}: success {rates['success_last']:.2f} at the last step, {rates['success_any']:.2f} at any step")
    if args.out:
        write_results(
            args.out,
            {
                "command": f"python benchmarks/ibrl_use.py {portable_run(args.run)} --batches {args.batches}"
                + (f" --episodes {args.episodes} --seed-base {args.seed_base}" if args.episodes else ""),
                **row,
                "wall_s": time.perf_counter() - start,
            },
        )


if __name__ == "__main__":
    main()
