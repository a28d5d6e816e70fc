"""Exact self-replay: the cell of a log's own policy, budget and seed *is* the logged run, for logs of every policy.

Whatever separates a replay cell from an online run is then its data (which branch each step executes), never the
machinery: the cell draws every proposal from its learner's generators as the online learner did (``logged`` mode
then executes the log's learner branch, which for its own run is the same action), asks the same gate with the
same random stream, and trains on the online schedule.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from sparq_replay.log.reader import open_run
from sparq_replay.querying.tuning import query_config_for
from sparq_replay.replay.cell import CellSpec
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.replay.walk import run_cell
from tests.conftest import tiny_config

BUDGET = 30.0
SEED = 3


@pytest.fixture(scope="module")
def own_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One tiny log per policy, collected as ``collect --budget 30`` collects (the rule cells follow)."""
    from sparq_replay.online.collect import collect_run

    out = tmp_path_factory.mktemp("own-logs")
    tiny = tiny_config()  # shorter than the tiny campaign: learning, queries and two evaluations all happen
    base = tiny_config(steps=160, learner=dataclasses.replace(tiny.learner, learning_starts=60),
                       eval=dataclasses.replace(tiny.eval, every=80, episodes=3))
    logs = {}
    for policy in ("no_oracle", "random", "always", "sparq"):
        budget = 0.0 if policy == "no_oracle" else BUDGET
        config = dataclasses.replace(base, query=query_config_for(base.query, budget))
        logs[policy] = out / collect_run(out, config, policy, SEED).run_id
    return logs


def _self_cell(log_dir: Path, policy: str, replay: str,
               seed: int = SEED) -> tuple[list[dict], list[int], list[dict], list[int], dict]:
    log = load_replay_log(log_dir)
    budget = 0.0 if policy == "no_oracle" else BUDGET
    spec = CellSpec(policy, budget, seed, str(log_dir), curve_points=log.steps // log.config.eval.every,
                    eval_episodes=log.config.eval.episodes, replay=replay)
    result, _ = run_cell(spec, log)
    run = open_run(log_dir, require_complete=True)
    queried = run.read("steps").sort_by("step").column("queried").to_pylist()
    evals = sorted(run.read("evals").to_pylist(), key=lambda e: e["step"])
    return result.curve, result.queries, evals, [i for i, q in enumerate(queried) if q], result.row


@pytest.mark.parametrize("policy", ["no_oracle", "random", "always", "sparq"])
def test_the_cell_of_a_logs_own_policy_budget_and_seed_is_the_logged_run(own_logs, policy):
    """Logged mode (the default): the same queries at the same steps and every evaluation equal, digit for digit."""
    curve, queries, evals, logged, row = _self_cell(own_logs[policy], policy, "logged")
    assert queries == logged
    assert row["action_gap"] == 0.0  # its learner draws exactly the logged actions
    if policy != "no_oracle":
        assert logged, "the log must hold queries for the test to say anything"
    assert [c["step"] for c in curve] == [e["step"] for e in evals]
    for c, e in zip(curve, evals, strict=True):
        for key in ("success_rate", "mean_return", "final_dist_median", "first_attempt_success"):
            assert c[key] == e[key], (policy, c["step"], key)


def test_the_own_proposal_mode_replays_a_labelled_log_exactly_too(own_logs):
    """``own`` simulates each unqueried proposal again from the logged state; for the log's own run that is the
    logged learner branch, so a SPARQ log (its executed branch sometimes the teacher's) is its run again."""
    curve, queries, evals, logged, _ = _self_cell(own_logs["sparq"], "sparq", "own")
    assert queries == logged
    assert [(c["success_rate"], c["mean_return"]) for c in curve] == [(e["success_rate"], e["mean_return"])
                                                                       for e in evals]


def test_a_cell_that_does_not_draw_its_proposals_drifts_from_its_run(own_logs, monkeypatch):
    """The check can fail: with the proposals after the warm-up not drawn (what logged mode did before; their
    values are not used there, the log's are) the cell trains on the same data with other noise, and its
    evaluations leave the logged run's."""
    import numpy as np

    from sparq_replay.learners.batched import BatchedSAC

    real = BatchedSAC.propose
    skipped = []

    def no_draw_after_warmup(self, obs, step):
        if step < self.config.learning_starts:
            return real(self, obs, step)
        skipped.append(step)
        return np.zeros((self.k, 2), dtype=np.float32)

    monkeypatch.setattr(BatchedSAC, "propose", no_draw_after_warmup)
    curve, _, evals, _, _ = _self_cell(own_logs["random"], "random", "logged")
    assert skipped
    assert [c["mean_return"] for c in curve] != [e["mean_return"] for e in evals]


def test_a_cell_of_another_seed_has_an_action_gap(own_logs):
    """Another learner seed on the same log: its own proposals leave the logged actions (the diagnostic is > 0),
    and its evaluations are not the logged run's."""
    curve, _, evals, _, row = _self_cell(own_logs["random"], "random", "logged", seed=SEED + 1)
    assert row["action_gap"] > 0.05
    assert [c["mean_return"] for c in curve] != [e["mean_return"] for e in evals]


def test_a_cells_episode_ends_where_its_own_executed_outcome_ends_it(own_logs):
    """On a no_oracle log, a cell that asks the teacher sees each answered success end its episode, although the
    log's learner went on with the same cube: `always` counts more episodes than the log, no_oracle exactly the
    log's (and so does the log's own cell, in the test above, whose evaluations are the run's)."""
    log_dir = own_logs["no_oracle"]
    log = load_replay_log(log_dir)
    rows = {}
    for policy in ("no_oracle", "always"):
        result, _ = run_cell(CellSpec(policy, 0.0 if policy == "no_oracle" else BUDGET, SEED, str(log_dir),
                                      curve_points=1, eval_episodes=1), log)
        rows[policy] = result.row
    assert rows["no_oracle"]["episodes"] == log.episodes
    budget = int(BUDGET / 100 * log.steps)  # always asks the first steps until its budget is spent
    answered_ends = sum(1 for i in range(log.steps) if i < budget and log.oracle.terminated[i]
                        and not log.episode_over()[i])
    assert answered_ends > 0
    assert rows["always"]["episodes"] == log.episodes + answered_ends
