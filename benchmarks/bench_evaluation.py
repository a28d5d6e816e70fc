"""Benchmark (not a test): where the held-out evaluation's time goes, and what batching it could save (issue 52.3).

A cell's held-out evaluation plays ``episodes`` full episodes (up to ``max_attempts`` attempts each) of the cell's
deterministic actor on the held-out cubes, one PyBullet attempt per action. Batching many cells' evaluations in one
physics process can share only what is not an attempt's own physics: the actor's forward pass (one ``nn.Linear``
chain per observation, the same bits as SB3's ``predict``) and the episode's reset. Each attempt's physics depends on
its member's own action, and PyBullet steps one simulation per client, serially, so no two members' attempts can be
one computation.

This measures, in one process, one torch thread, the quick campaign's env and held-out set, ``--members`` actors of
a batched learner (SB3's initial weights, one seed each):

- the evaluation as the walk runs it (:class:`~sparq_replay.sim.evaluate.Evaluator`, one member after another),
  split into the actors' calls, the attempts (``env.step``) and the resets;
- the actors' forward passes batched: every member's observation of the same cube and attempt in one call of the
  batched actor (what a batched evaluation would run instead of the per-member calls), against the per-member calls
  on the same observations.

It prints each share and the ceiling: the evaluation's time if the actors' and resets' time were free.

    python benchmarks/bench_evaluation.py [--members 8] [--rounds 2]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()

    import torch

    from sparq_replay.config import load_campaign
    from sparq_replay.learners.batched import BatchedSAC
    from sparq_replay.sim.evaluate import Evaluator

    torch.set_num_threads(1)
    config = load_campaign("quick")
    evaluator = Evaluator(config.env, config.eval, config.learner.gamma)
    env = evaluator.env
    model = BatchedSAC(config.learner, env.observation_space, env.action_space, list(range(1, args.members + 1)))
    actors = [model.actor(k) for k in range(args.members)]
    split: dict[str, list[float]] = {"actor": [], "attempt": [], "reset": [], "whole": []}
    seen: list[np.ndarray] = []
    attempts = 0
    for _ in range(args.rounds):
        t_actor = t_attempt = t_reset = 0.0
        t0 = time.perf_counter()
        for act in actors:
            for k in range(evaluator.n):
                t = time.perf_counter()
                obs, _ = env.reset(options={"episode": k})
                t_reset += time.perf_counter() - t
                done = False
                while not done:
                    t = time.perf_counter()
                    action = act(obs)
                    t_actor += time.perf_counter() - t
                    seen.append(obs)
                    t = time.perf_counter()
                    obs, _, terminated, truncated, _ = env.step(action)
                    t_attempt += time.perf_counter() - t
                    attempts += 1
                    done = terminated or truncated
        split["whole"].append(time.perf_counter() - t0)
        split["actor"].append(t_actor)
        split["attempt"].append(t_attempt)
        split["reset"].append(t_reset)
    evaluator.close()

    # The forward passes batched: the members' observations of one cube and attempt in one call (the batched actor
    # over all members), against the per-member calls on the same observations.
    rows = np.stack(seen[: 200 * args.members]).astype(np.float32)
    groups = rows[: (len(rows) // args.members) * args.members].reshape(-1, args.members, rows.shape[1])
    with torch.no_grad():
        t = time.perf_counter()
        for group in groups:
            x = torch.as_tensor(group).unsqueeze(1)  # (members, 1, obs)
            for layer in model.actor_body:
                x = torch.relu(layer(x))
            torch.tanh(model.actor_mu(x))
        batched = time.perf_counter() - t
    t = time.perf_counter()
    for group in groups:
        for k, act in enumerate(actors):
            act(group[k])
    single = time.perf_counter() - t

    whole = statistics.median(split["whole"])
    per_round = attempts / args.rounds
    print(f"{args.members} members x {config.eval.episodes} held-out cubes, {per_round:.0f} attempts a round "
          f"({per_round / (args.members * config.eval.episodes):.2f} an episode), median of {args.rounds} rounds")
    for name in ("attempt", "actor", "reset"):
        part = statistics.median(split[name])
        print(f"  {name:8s} {part:7.3f} s  {part / whole:6.1%} of the evaluation  "
              f"({part / per_round * 1e3:.3f} ms an attempt)")
    print(f"  whole    {whole:7.3f} s")
    print(f"forward passes, {len(groups)} steps of {args.members} members: per member {single * 1e3:.1f} ms, "
          f"batched {batched * 1e3:.1f} ms ({single / batched:.1f}x)")
    ceiling = statistics.median(split["attempt"])
    print(f"ceiling of any batching in one process (attempts only): {ceiling / whole:.3f}x the evaluation's time")


if __name__ == "__main__":
    main()
