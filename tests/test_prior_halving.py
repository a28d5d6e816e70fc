"""The prior halving (``tune --pruner prior``): its order of play, its calibration read online, and its guarantee —
a wrong prior delays the winner but never drops it — checked over every order of a small field and over many
shuffled priors of a larger one (pure arithmetic on made-up curves: no run is needed to check a schedule)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sparq_replay.tune.confirm import simulate_halving
from sparq_replay.tune.prior_halving import MIN_FIT, Job, PriorHalving, simulate_prior_halving

STOPS = [100, 200, 300]


def _flat(values: list[float]) -> dict[int, list[float]]:
    return {c: [v, v, v] for c, v in enumerate(values)}


def test_a_right_prior_finds_the_winner_early_and_a_flat_one_plays_every_first_rung_first():
    curves = _flat([0.1, 0.5, 0.9, 0.3, 0.7, 0.2, 0.4, 0.6])
    right = simulate_prior_halving(curves, {c: v[0] for c, v in curves.items()}, 2, STOPS, 2)
    flat = simulate_prior_halving(curves, dict.fromkeys(curves, 0.0), 2, STOPS, 2)
    sync_pick, sync_steps = simulate_halving(curves, 2, STOPS, 2)
    assert right.pick == flat.pick == sync_pick == 2
    # The right prior plays 2, 4 and 7 first; at the third the line exists and stands in, exactly, for the five
    # unplayed, so 2 goes on; the halving takes two of the four past the second rung, and 4, played but not there,
    # stands above everyone until it is measured there: 4 to the second rung, then 2 to the end.
    assert right.steps_to_pick == 2 * (3 * 100 + 100 + 100 + 100)
    # A flat prior has no line: nothing is promoted before it is sure to be, the synchronous halving's steps.
    assert flat.steps_to_pick > right.steps_to_pick
    assert flat.steps == sync_steps and set(flat.finished) == {2, 4}
    assert right.steps == sync_steps  # and a right prior promotes no one the values would not


def test_the_calibration_reads_a_backward_replay_backwards():
    values = [0.1, 0.5, 0.9, 0.3, 0.7, 0.2]
    state = PriorHalving({c: -v for c, v in enumerate(values)}, 3, 2)  # the replay ranks exactly backwards
    played = []
    while (job := state.next_job()) is not None and job.rung == 0 and len(played) < MIN_FIT + 1:
        played.append(job.candidate)
        state.record(job, values[job.candidate])
    # Before the line: the replay's order (its best, the online worst, first); once MIN_FIT have played, the line's
    # negative slope turns the order round and the online best is played next.
    assert played[:MIN_FIT] == [0, 5, 3]
    line = state.line()
    assert line is not None and line.b < 0
    assert played[MIN_FIT] == 2


def test_a_rung_is_recorded_once_and_in_order():
    state = PriorHalving({0: 0.1, 1: 0.2}, 3, 2)
    state.record(Job(0, 0), 0.5)
    with pytest.raises(ValueError, match="rung 2 after 1"):
        state.record(Job(0, 2), 0.5)
    with pytest.raises(ValueError, match="needs a prior"):
        PriorHalving({}, 3, 2)


def _fixed_point(state: PriorHalving) -> bool:
    """Every candidate the synchronous halving on the online values takes to a rung has played it (the state
    ``next_job`` must end in), checked with the pruner's own ``halve`` on the recorded values alone."""
    field = set(state.prior)
    for rung in range(state.rungs - 1):
        if any(state.reached(c) <= rung for c in field):
            return False
        field = _halve({c: state.values[c][rung] for c in field})
    return all(state.reached(c) == state.rungs for c in field)


def test_every_order_of_a_small_field_plays_every_first_rung_and_never_drops_the_flat_winner():
    """Every one of the 720 priors (orders) of six candidates: all play their first rung, the schedule ends at its
    fixed point, and with flat curves (a candidate's value the same at every rung, so the online values alone fix
    who is within the quotas) the pick is the best candidate, whatever the order."""
    values = [0.1, 0.5, 0.9, 0.3, 0.7, 0.2]
    curves = _flat(values)
    for order in itertools.permutations(range(6)):
        prior = {c: float(-rank) for rank, c in enumerate(order)}
        state = PriorHalving(prior, 3, 2)
        while (job := state.next_job()) is not None:
            state.record(job, curves[job.candidate][job.rung])
        assert all(state.reached(c) >= 1 for c in prior)
        assert _fixed_point(state) and state.pick() == 2, order


def test_a_shuffled_prior_on_drifting_curves_plays_every_first_rung_and_keeps_the_online_quota():
    """Curves that move between rungs (a candidate's value drifts, so the order can matter): over 300 shuffled
    priors of 12 candidates, every first rung is played, every candidate the last online values place first at
    every rung reaches the end, and the steps are never below the synchronous halving's first rungs."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        base = rng.uniform(0, 1, 12)
        curves = {c: list(np.clip(base[c] + np.cumsum(rng.normal(0, 0.05, 3)), 0, 1)) for c in range(12)}
        got = simulate_prior_halving(curves, dict(enumerate(rng.permutation(base))), 2, STOPS, 3)
        assert got.steps >= 12 * 3 * STOPS[0]
        state = PriorHalving(dict(enumerate(rng.permutation(base))), 3, 2)
        while (job := state.next_job()) is not None:
            state.record(job, curves[job.candidate][job.rung])
        assert all(state.reached(c) >= 1 for c in range(12)) and _fixed_point(state)
        first = max(range(12), key=lambda c: min(curves[c]))  # first at every rung if it leads on its worst value
        if all(min(curves[first]) > max(curves[c]) for c in range(12) if c != first):
            assert state.reached(first) == 3


def _drifting(rng: np.random.Generator, n: int) -> dict[int, list[float]]:
    base = rng.uniform(0, 1, n)
    return {c: list(np.clip(base[c] + np.cumsum(rng.normal(0, 0.08, 3)), 0, 1)) for c in range(n)}


def test_with_no_prior_it_is_the_synchronous_halving_and_with_any_prior_it_keeps_the_halvings_candidates():
    """On 400 fields of drifting curves (a candidate's value moves between rungs by more than the gaps between
    candidates, so order could matter): a flat prior spends exactly the synchronous halving's steps and picks its
    pick; a prior of no information (shuffled) takes every candidate the halving takes to the end there too, so its
    pick is at least as good at the end, and spends at least the halving's steps."""
    rng = np.random.default_rng(11)
    for trial in range(400):
        n = int(rng.integers(3, 17))
        curves = _drifting(rng, n)
        pick, steps = simulate_halving(curves, 2, STOPS, 3)
        flat = simulate_prior_halving(curves, dict.fromkeys(curves, 0.5), 2, STOPS, 3)
        assert (flat.pick, flat.steps) == (pick, steps), trial
        survivors = set(curves)
        for j in range(len(STOPS) - 1):
            survivors = {c for c in survivors if c in _halve({c: curves[c][j] for c in survivors})}
        shuffled = simulate_prior_halving(curves, dict(enumerate(rng.uniform(0, 1, n))), 2, STOPS, 3)
        assert survivors <= set(shuffled.finished) and shuffled.steps >= steps, trial
        assert curves[shuffled.pick][-1] >= curves[pick][-1], trial


def _halve(values: dict[int, float]) -> set[int]:
    from sparq_replay.tune.confirm import halve

    return halve(values, 2)
