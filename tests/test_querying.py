"""Query policies: the budget cap for every registered policy, SPARQ's rules, Random's rate, user policies."""

from __future__ import annotations

import math
import sys
import textwrap

import numpy as np
import pytest
from scipy.stats import binomtest

from sparq_replay.config import QueryConfig
from sparq_replay.querying import REGISTRY, LearnerDiagnostics, PolicyLoadError, QueryGate, make_policy
from sparq_replay.querying.gate import budget_queries
from sparq_replay.querying.interventions import INTERVENTIONS
from sparq_replay.querying.progress import ProgressTracker

DIAG = LearnerDiagnostics(0.0, 0.0, 0.0, 0.1)


def drive(gate: QueryGate, steps: int, reward_fn=lambda t: 0.0, episode_len: int = 5) -> list[bool]:
    """Run a gate over a synthetic stream (no simulator needed: policies see only the context)."""
    queried = []
    for step in range(steps):
        ctx = gate.context(step, step // episode_len, step % episode_len, np.zeros(2), np.zeros(2), DIAG)
        queried.append(gate.decide(ctx).query)
        gate.observe(reward_fn(step), 0.1, (step + 1) % episode_len == 0)
    return queried


def make_gate(name: str, budget: int, steps: int, config: QueryConfig | None = None, seed: int = 0) -> QueryGate:
    config = config or QueryConfig()
    return QueryGate(make_policy(name, config), budget, steps, ProgressTracker(config.progress, config.window),
                     np.random.default_rng(seed))


@pytest.mark.parametrize("name", [*REGISTRY, *INTERVENTIONS])
@pytest.mark.parametrize("budget", [0, 7, 50])
def test_no_policy_exceeds_the_budget(name, budget):
    gate = make_gate(name, budget, 400, QueryConfig(random_p=0.9, patience=1, cooldown=0))
    queried = drive(gate, 400, reward_fn=lambda t: -float(t))
    assert sum(queried) <= budget
    assert gate.remaining == budget - sum(queried)


def test_no_oracle_never_queries():
    assert not any(drive(make_gate("no_oracle", 1000, 500), 500))


def test_always_takes_the_first_b_steps():
    queried = drive(make_gate("always", 30, 200), 200)
    assert queried[:30] == [True] * 30 and not any(queried[30:])


@pytest.mark.parametrize("p", [0.05, 0.25, 0.6])
def test_random_queries_at_rate_p(p):
    n = 4000
    k = sum(drive(make_gate("random", n, n, QueryConfig(random_p=p)), n))
    assert binomtest(k, n, p).pvalue > 1e-3


def test_sparq_respects_cooldown():
    cooldown = 4
    queried = drive(make_gate("sparq", 1000, 300, QueryConfig(patience=1, cooldown=cooldown)), 300)
    hits = [i for i, q in enumerate(queried) if q]
    assert len(hits) > 10
    assert min(np.diff(hits)) == cooldown + 1


def test_sparq_waits_for_patience_while_improving_then_queries_when_stagnant():
    patience = 12
    config = QueryConfig(patience=patience, cooldown=0, window=1, worsen_eps=1e9)
    gate = make_gate("sparq", 1000, 400, config)
    # Returns improve every episode for 200 steps (no query may fire), then stay flat (stagnation).
    queried = drive(gate, 400, reward_fn=lambda t: float(min(t, 200)), episode_len=5)
    assert not any(queried[:200])
    first = next(i for i, q in enumerate(queried) if q)
    assert 200 + patience - 5 <= first <= 200 + patience + 5


def test_sparq_queries_on_worsening():
    config = QueryConfig(patience=10_000, cooldown=0, window=1, worsen_eps=0.5)
    gate = make_gate("sparq", 1000, 100, config)
    queried = drive(gate, 100, reward_fn=lambda t: 0.0 if t < 50 else -10.0, episode_len=5)
    assert not any(queried[:50]) and any(queried[50:60])


def test_progress_tracker_dist_proxy():
    tr = ProgressTracker("dist", window=2)
    tr.observe(0.0, 0.2, False)
    assert math.isnan(tr.stats().j)
    tr.observe(0.0, 0.1, False)
    assert tr.stats().j == pytest.approx(-0.15)
    tr.observe(0.0, 0.3, False)
    assert tr.stats().delta_j == pytest.approx(-0.05)


def test_budget_is_floor_of_percentage():
    assert budget_queries(5, 2500) == 125
    assert budget_queries(12.6, 1000) == 126
    assert budget_queries(0.01, 50) == 0


USER_POLICY = '''
import numpy as np
from sparq_replay.querying import Decision

class EveryThird:
    def __init__(self, config):
        self.config = config
    def reset(self, rng: np.random.Generator) -> None:
        pass
    def decide(self, ctx):
        return Decision(ctx.step % 3 == 0, "third")

class NotAPolicy:
    def __init__(self, config):
        pass
'''


@pytest.fixture()
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_policies.py").write_text(textwrap.dedent(USER_POLICY))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "my_policies"
    sys.modules.pop("my_policies", None)


def test_user_policy_loads_by_module_and_class(user_module):
    gate = make_gate(f"{user_module}:EveryThird", 1000, 30)
    assert drive(gate, 9) == [True, False, False] * 3


@pytest.mark.parametrize("name", ["nope", "no_such_module_xyz:Cls", "my_policies:Missing", "my_policies:NotAPolicy"])
def test_bad_policies_are_rejected(user_module, name):
    with pytest.raises(PolicyLoadError):
        make_policy(name, QueryConfig())


def test_config_to_dict_is_what_json_gives_back():
    import json

    from sparq_replay.config import CampaignConfig, to_dict

    d = to_dict(CampaignConfig(policies=("random", "sparq")))
    assert d == json.loads(json.dumps(d)) and d["policies"] == ["random", "sparq"]
    assert d["learner"]["net_arch"] == [64, 64]


@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_policy_says_whether_it_reads_diagnostics(name):
    """The replay skips the learner call for policies that never read diagnostics; each built-in says so."""
    from sparq_replay.querying.registry import reads_diagnostics

    policy = make_policy(name, QueryConfig())
    assert hasattr(type(policy), "reads_diagnostics")
    assert reads_diagnostics(policy) == (name == "uncertainty")


def _episodes_of_varied_length(steps: int, seed: int = 5) -> list[tuple[int, int]]:
    """(episode, attempt index) of a stream whose episodes end after 1 to 5 attempts, as a learning run's do."""
    rng, out, episode = np.random.default_rng(seed), [], 0
    while len(out) < steps:
        out += [(episode, t) for t in range(int(rng.integers(1, 6)))]
        episode += 1
    return out[:steps]


@pytest.mark.parametrize("name", ["any-attempt", "first-attempts", "late-attempts", "front-loaded", "back-loaded"])
def test_an_intervention_spends_its_budget_on_its_eligible_steps_only(name):
    """3,000 steps at a 10 % budget: every query falls on an eligible step, and the arm spends nearly the whole
    budget (the rate rule spreads it over the eligible steps expected to remain), so arms compare at one count."""
    from sparq_replay.querying.interventions import LATE, WINDOW

    steps, budget = 3000, 300
    stream = _episodes_of_varied_length(steps)
    gate = make_gate(name, budget, steps, seed=3)
    chosen = []
    for step, (episode, t) in enumerate(stream):
        if gate.decide(gate.context(step, episode, t, np.zeros(2), np.zeros(2), DIAG)).query:
            chosen.append((step, t))
        gate.observe(0.0, 0.1, step + 1 == steps or stream[step + 1][0] != episode)
    rule = {"any-attempt": lambda s, t: True, "first-attempts": lambda s, t: t == 0,
            "late-attempts": lambda s, t: t >= LATE, "front-loaded": lambda s, t: s < WINDOW * steps,
            "back-loaded": lambda s, t: s >= (1 - WINDOW) * steps}[name]
    assert all(rule(s, t) for s, t in chosen)
    assert 0.9 * budget <= len(chosen) <= budget
    if name in ("any-attempt", "first-attempts", "late-attempts"):  # spread over training, not spent early
        assert 0.35 < sum(s < steps / 2 for s, _ in chosen) / len(chosen) < 0.65


def test_sparq_first_places_sparq_queries_on_first_attempts_only():
    config = QueryConfig(patience=3, cooldown=2)
    first, plain = make_gate("sparq-first", 100, 600, config), make_gate("sparq", 100, 600, config)
    stream = _episodes_of_varied_length(600)
    placed = {"sparq-first": [], "sparq": []}
    for gate, name in ((first, "sparq-first"), (plain, "sparq")):
        for step, (episode, t) in enumerate(stream):
            if gate.decide(gate.context(step, episode, t, np.zeros(2), np.zeros(2), DIAG)).query:
                placed[name].append(t)
            gate.observe(0.0, 0.1, step + 1 == 600 or stream[step + 1][0] != episode)
    assert placed["sparq-first"] and set(placed["sparq-first"]) == {0}
    assert set(placed["sparq"]) - {0}  # plain SPARQ also queries later attempts on this stream
