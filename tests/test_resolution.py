"""The front's one sentence on whether its seeds tell each budget's best policy from the next."""

from __future__ import annotations

from sparq_replay.report.resolution import resolution_note


def _row(policy: str, budget: float, mean: float, half: float, seeds: int = 4) -> dict:
    return {"policy": policy, "budget_pct": budget, "seeds": seeds, "success_rate": mean,
            "success_rate_ci_low": mean - half, "success_rate_ci_high": mean + half}


def test_a_front_whose_intervals_separate_its_best_says_more_seeds_would_not_change_the_order():
    rows = [_row("no_oracle", 0.0, 0.5, 0.2), _row("always", 5.0, 0.9, 0.04), _row("random", 5.0, 0.6, 0.1)]
    assert "told from the next by its interval" in resolution_note(rows)


def test_an_undecided_budget_is_named_with_the_seeds_that_would_narrow_it_to_the_gap():
    rows = [_row("always", 5.0, 0.9, 0.04), _row("random", 5.0, 0.6, 0.1),  # 5 %: told apart
            _row("sparq", 10.0, 0.8, 0.2), _row("random", 10.0, 0.7, 0.2)]  # 10 %: a gap of 0.1, half-widths 0.2
    note = resolution_note(rows)
    assert "at 10 % (sparq 0.80 against random 0.70)" in note and "5 %" not in note
    # the median half-width over the four rows is 0.15; 4 x (0.15 / 0.1)^2 = 9
    assert "`--n-seeds 9`" in note and "undecided" in note


def test_policies_too_close_for_any_suggested_seeds_are_said_to_be_so():
    rows = [_row("sparq", 10.0, 0.71, 0.2), _row("random", 10.0, 0.70, 0.2)]
    note = resolution_note(rows)
    assert "too small" in note and "--n-seeds" not in note
    assert resolution_note([_row("random", 10.0, 0.7, 0.2)]) is None  # one policy a budget: nothing to tell apart
