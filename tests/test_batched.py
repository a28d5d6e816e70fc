"""The batched SAC equals SB3's SAC: parameter by parameter and loss by loss, then whole replay cells."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure

from sparq_replay.config import LearnerConfig
from sparq_replay.learners.batched import BatchedSAC
from sparq_replay.learners.gated_sac import GatedSAC, sac_kwargs
from sparq_replay.querying import REGISTRY
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.replay.walk import run_cell, walk_cells
from sparq_replay.sim.env import PickCubeEnv

STEPS = 200


def _transitions(log):
    """The log's real transitions, both branches of every step (480 from the tiny log)."""
    out = []
    for i in range(log.steps):
        for b in (log.learner, log.oracle):
            out.append((log.obs[i], b.next_obs[i], b.action[i], float(b.reward[i]), bool(b.terminated[i]),
                        bool(b.truncated[i])))
    return out


def _sb3_params(model: SAC) -> list[torch.Tensor]:
    actor = [p for _, p in sorted(model.actor.named_parameters())]
    critics = [p for q in (model.critic, model.critic_target) for _, p in sorted(q.named_parameters())]
    alpha = model.log_ent_coef if model.log_ent_coef is not None else model.ent_coef_tensor.reshape(1)
    return [*actor, *critics, alpha]


def _member_params(b: BatchedSAC, k: int) -> list[torch.Tensor]:
    """Member k's parameters in the order of :func:`_sb3_params` (sorted SB3 names)."""
    body = {f"latent_pi.{2 * j}": layer for j, layer in enumerate(b.actor_body)}
    actor_layers = {**body, "log_std": b.actor_log_std, "mu": b.actor_mu}
    actor = [getattr(actor_layers[name], kind)[k].reshape(-1 if kind == "bias" else actor_layers[name].weight.shape[1:])
             for name in sorted(actor_layers) for kind in ("bias", "weight")]
    out = actor
    for stack in (b.critic, b.critic_target):
        for c in (0, 1):
            for j in range(len(stack)):
                out += [stack[j].bias[c * b.k + k].reshape(-1), stack[j].weight[c * b.k + k]]
    alpha = b.log_ent_coef if b.tune_alpha else b.ent_coef_tensor
    return [*out, alpha[k].reshape(1)]


def _sb3_run(config: LearnerConfig, env, seed: int, data, steps: int):
    model = GatedSAC("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **sac_kwargs(config))
    model.set_logger(configure(None, []))
    for o, no, a, r, term, trunc in data:
        model.replay_buffer.add(o[None], no[None], a[None], np.array([r], np.float32), np.array([term or trunc]),
                                [{"TimeLimit.truncated": trunc and not term}])
    params, losses = [], []
    for _ in range(steps):
        model.train(gradient_steps=1, batch_size=config.batch_size)
        v = model.logger.name_to_value
        losses.append((v["train/actor_loss"], v["train/critic_loss"], v.get("train/ent_coef_loss", 0.0),
                       v["train/ent_coef"]))
        params.append([p.detach().clone() for p in _sb3_params(model)])
    return params, losses


def _batched_run(config: LearnerConfig, env, seeds: list[int], data, steps: int):
    b = BatchedSAC(config, env.observation_space, env.action_space, seeds, capacity=len(data))
    k = np.arange(len(seeds))
    for o, no, a, r, term, trunc in data:
        rep = lambda x: np.tile(np.asarray(x), (len(seeds), 1))  # noqa: E731
        b.add(k, rep(o), rep(no), rep(a), np.full(len(seeds), r), np.full(len(seeds), term), np.full(len(seeds), trunc))
    params, losses = [], []
    for _ in range(steps):
        info = b.train(1, config.batch_size)
        losses.append(info)
        params.append([[p.detach().clone() for p in _member_params(b, m)] for m in range(len(seeds))])
    return params, losses


@pytest.fixture(scope="module")
def setting(tiny_no_oracle_run):
    torch.set_num_threads(1)
    log = load_replay_log(tiny_no_oracle_run)
    env = PickCubeEnv(log.config.env, gamma=log.config.learner.gamma, seed=0)
    yield log.config.learner, env, _transitions(log)
    env.close()


@pytest.mark.parametrize(("buffer_size", "ent_coef"), [(100_000, None), (300, None), (100_000, "0.05")],
                         ids=["log-config", "ring-wraps", "fixed-alpha"])
def test_one_member_is_sb3_bit_for_bit(setting, buffer_size, ent_coef):
    """K = 1: after every one of 200 gradient steps, every parameter and every loss is exactly SB3's."""
    config, env, data = setting
    config = dataclasses.replace(config, buffer_size=buffer_size, ent_coef=ent_coef or config.ent_coef)
    ref_params, ref_losses = _sb3_run(config, env, 5, data, STEPS)
    params, losses = _batched_run(config, env, [5], data, STEPS)
    for step in range(STEPS):
        for a, b in zip(ref_params[step], params[step][0], strict=True):
            assert torch.equal(a, b), f"parameter differs at gradient step {step}"
        info = losses[step]
        got = (info.actor_loss[0], info.critic_loss[0], info.ent_coef_loss[0], info.ent_coef[0])
        assert tuple(np.float32(x) for x in got) == tuple(np.float32(x) for x in ref_losses[step]), step


def test_every_member_of_a_batch_is_its_own_sb3(setting):
    """K = 3 members with different seeds: each stays bit-equal to its own SB3 SAC for 200 steps (exact, no
    tolerance: the one-output layer and the weight gradients are computed with SB3's kernels, see batched.py)."""
    config, env, data = setting
    seeds = [0, 7, 123]
    params, _ = _batched_run(config, env, seeds, data, STEPS)
    for m, seed in enumerate(seeds):
        ref_params, _ = _sb3_run(config, env, seed, data, STEPS)
        for step in (0, STEPS // 2, STEPS - 1):
            assert all(torch.equal(a, b) for a, b in zip(ref_params[step], params[step][m], strict=True)), (seed, step)


@pytest.mark.slow  # whole cells, ~45 s; every parameter and loss after every step stays in the default suite (above)
def test_replay_cells_with_the_batched_learner_equal_the_sb3_cells(tiny_no_oracle_run):
    """Every registered policy, two seeds, walked in lockstep as one batch of 12 against 12 separate SB3 cells:
    the same queries, curves and frontier rows (so a cell does not depend on the batch it runs in)."""
    log = load_replay_log(tiny_no_oracle_run)
    specs = [CellSpec(p, 20.0, s, str(tiny_no_oracle_run), curve_points=2, eval_episodes=3)
             for p in REGISTRY for s in (0, 1)]
    batched, _ = walk_cells(specs, log, learner="batched")
    drop = lambda row: {k: v for k, v in row.items() if k != "wall_time"}  # noqa: E731
    for spec, got in zip(specs, batched, strict=True):
        ref, _ = run_cell(spec, log, learner="sb3")
        assert got.queries == ref.queries and got.curve == ref.curve and drop(got.row) == drop(ref.row), spec


def test_the_sb3_methods_we_override_keep_their_signatures():
    """GatedSAC overrides two private SB3 methods; a release that changes them must fail here, not silently."""
    sample = list(inspect.signature(SAC._sample_action).parameters)
    store = list(inspect.signature(SAC._store_transition).parameters)
    assert sample == ["self", "learning_starts", "action_noise", "n_envs"]
    assert store == ["self", "replay_buffer", "buffer_action", "new_obs", "reward", "dones", "infos"]


#: In the default suite: SPARQ at a seed not the log's (it queries, and its proposals are not the logged ones).
#: Random and the uncertainty gate, with them in one batch, run with ``-m slow`` (the three together ~45 s).
OWN_CELLS = [pytest.param((("sparq", 3),), id="sparq"),
             pytest.param((("random", 0), ("sparq", 3), ("uncertainty", 0)), id="three-in-a-batch",
                          marks=pytest.mark.slow)]


@pytest.mark.parametrize("cells", OWN_CELLS)
def test_own_proposal_cells_with_the_batched_learner_equal_the_sb3_cells(tiny_no_oracle_run, cells):
    """The own-proposal replay (each cell's own learner proposes, its attempt simulated from the logged state)
    draws its proposals from the learners' generators: batched and SB3 members still give the same cells."""
    log = load_replay_log(tiny_no_oracle_run)
    specs = [CellSpec(p, 20.0, s, str(tiny_no_oracle_run), curve_points=1, eval_episodes=1, replay="own")
             for p, s in cells]
    batched, _ = walk_cells(specs, log, learner="batched")
    drop = lambda row: {k: v for k, v in row.items() if k != "wall_time"}  # noqa: E731
    for spec, got in zip(specs, batched, strict=True):
        ref, _ = run_cell(spec, log, learner="sb3")
        assert got.queries == ref.queries and got.curve == ref.curve and drop(got.row) == drop(ref.row), spec


def test_an_own_proposal_cell_of_the_logs_own_policy_and_seed_is_the_logged_run(tiny_no_oracle_run):
    """Replayed with its own seed, own proposals and no queries, a no_oracle log is its own online run again:
    the learner proposes what the logged one proposed and sees what it saw, so the evaluations agree (to the
    last digits that PyBullet's trace across attempts can move, see tests/test_state.py)."""
    log = load_replay_log(tiny_no_oracle_run)
    every = log.config.eval.every
    spec = CellSpec("no_oracle", 0.0, log.run.manifest.seed, str(tiny_no_oracle_run),
                    curve_points=log.steps // every, eval_episodes=log.config.eval.episodes, replay="own")
    result, _ = run_cell(spec, log, learner="batched")
    online = log.run.read("evals").to_pylist()
    assert [c["step"] for c in result.curve] == [e["step"] for e in online]
    for c, e in zip(result.curve, online, strict=True):
        assert c["success_rate"] == e["success_rate"] and abs(c["mean_return"] - e["mean_return"]) < 1e-6


def test_a_version_1_log_is_refused_by_the_own_proposal_replay_only():
    from .test_state import V1_LOG

    log = load_replay_log(V1_LOG)
    run_cell(CellSpec("random", 20.0, 0, str(V1_LOG), curve_points=1, eval_episodes=1), log, learner="batched")
    with pytest.raises(ValueError, match="pre-attempt state"):
        run_cell(CellSpec("random", 20.0, 0, str(V1_LOG), curve_points=1, eval_episodes=1, replay="own"), log)
