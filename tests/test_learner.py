"""The learner: Eq. 1, the oracle's action in the replay buffer, shadow proposals."""

from __future__ import annotations

import math

import duckdb
import numpy as np
import pytest

from sparq_replay.config import LearnerConfig
from sparq_replay.learners.gated_sac import correction_feedback, effective_reward, shadow_reward


def test_effective_reward_terms():
    cfg = LearnerConfig(query_cost=0.05, lambda_f=10.0)
    assert effective_reward(1.0, queried=False, config=cfg) == 1.0
    assert effective_reward(1.0, queried=True, config=cfg) == pytest.approx(0.95)
    assert correction_feedback(np.array([0.0, 0.0]), np.array([0.0, 0.0])) == 0.0
    assert correction_feedback(np.array([-1.0, -1.0]), np.array([1.0, 1.0])) == pytest.approx(-1.0)
    f = correction_feedback(np.array([0.0, 0.0]), np.array([0.3, 0.4]))
    assert f == pytest.approx(-0.5 / (2 * math.sqrt(2)))
    assert shadow_reward(1.0, f, cfg) == pytest.approx(1.0 - 0.05 + 10.0 * f)


def test_logged_rewards_follow_eq1(tiny_run):
    con = duckdb.connect()
    steps = f"'{tiny_run}/steps/*.parquet'"
    rows = con.execute(f"""
        SELECT max(abs(reward_eff - (CASE WHEN executed = 'oracle' THEN oracle_reward ELSE learner_reward END)
                       + 0.05 * queried::INT)),
               max(abs(reward_shadow - (oracle_reward - 0.05 + 10.0 * f))) FILTER (WHERE queried),
               count(*) FILTER (WHERE NOT queried AND f <> 0)
        FROM {steps}""").fetchone()
    assert rows[0] < 1e-9 and rows[1] < 1e-6 and rows[2] == 0


def test_replay_buffer_holds_the_oracle_action_and_the_shadow():
    """A short run in memory: at queried steps the buffer holds the oracle's answer and then the proposal."""
    import tempfile
    from pathlib import Path

    from sparq_replay.online.collect import OnlineSession

    from .conftest import tiny_config

    with tempfile.TemporaryDirectory() as tmp:
        cfg = tiny_config(steps=30, name="buf")
        session = OnlineSession(Path(tmp) / "r", cfg, "always", 0)
        session.run()
        buf = session.model.replay_buffer
        con = duckdb.connect()
        rows = con.execute(f"SELECT oracle_ax, oracle_ay, learner_ax, learner_ay, queried "
                           f"FROM '{tmp}/r/steps/*.parquet' ORDER BY step").fetchall()
    # `always` with a 30 % budget: 9 queried steps, each storing shadow then executed; then 21 plain steps.
    assert sum(r[4] for r in rows) == 9
    assert buf.pos == 9 * 2 + 21
    for i in range(9):
        shadow, executed = buf.actions[2 * i, 0], buf.actions[2 * i + 1, 0]
        np.testing.assert_allclose(executed, rows[i][:2], atol=1e-6)
        np.testing.assert_allclose(shadow, rows[i][2:4], atol=1e-6)
    np.testing.assert_allclose(buf.actions[18, 0], rows[9][2:4], atol=1e-6)
