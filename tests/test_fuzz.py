"""Fuzzing the inputs a user types: every CLI option parser and the campaign TOML. Whatever comes in, the answer
is a config (or exit 0) or one line ``error: ...`` and exit 2 -- never a traceback. Nothing heavy runs: each
command is given a log or folder that does not exist, so it stops after parsing."""

from __future__ import annotations

import json
import math
import string

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sparq_replay.cli import main
from sparq_replay.config import CampaignConfig, ConfigError, load_campaign
from sparq_replay.online.campaign import campaign_from
from sparq_replay.querying.registry import PolicyLoadError

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

text = st.text(alphabet=string.printable + "äé中😀\u200b", max_size=30)
numbers = st.one_of(st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from(["nan", "inf", "-inf", "1e309", "", " ", "0", "-1", "5,5", "1,,2"]))
option_value = st.one_of(text, numbers.map(str))


def _run(argv, capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in argv])
    err = capsys.readouterr().err
    return int(exit_info.value.code or 0), err


def _one_line_error(code: int, err: str) -> None:
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err
    if code == 2:
        lines = [line for line in err.strip().splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), err


COMMANDS = {
    "frontier": ["--budgets", "--seeds", "--policy", "--jobs", "--curve-points", "--eval-episodes", "--sparq-tuning",
                 "--learner", "--replay", "--format"],
    "validate": ["--budgets", "--seeds", "--policy", "--cubes", "--replay", "--last-k", "--fresh-seeds", "--jobs",
                 "--sparq-tuning"],
    "explain": ["--budgets", "--seeds", "--scenarios", "--window", "--grid-points", "--headroom-points",
                "--eval-episodes", "--jobs"],
    "collect": ["--steps", "--seeds", "--seed", "--budget", "--policy", "--jobs", "--cube-seed", "--sparq-tuning"],
    "table": ["--format"],
    "sql": ["--format"],
}


@FUZZ
@given(command=st.sampled_from(sorted(COMMANDS)), data=st.data())
def test_every_option_parser_answers_in_one_line(command, data, tmp_path_factory, capsys):
    missing = tmp_path_factory.mktemp("fuzz") / "does-not-exist-ü"
    options = data.draw(st.lists(st.sampled_from(COMMANDS[command]), min_size=1, max_size=3, unique=True))
    argv = [command]
    for opt in options:
        argv += [opt, data.draw(option_value)]
    if command in ("frontier", "validate", "explain"):
        argv += ["--log", missing]
    elif command == "collect":
        argv += ["--resume", "--force", "--runs", missing]  # refused after parsing, before any run starts
    elif command == "table":
        argv += ["--runs", missing]
    else:
        argv += ["SELECT 1", "--runs", missing, "--results", missing]
    code, err = _run(argv, capsys)
    _one_line_error(code, err)
    assert not missing.exists()


@FUZZ
@given(policies=st.one_of(st.none(), st.lists(text, max_size=3).map(tuple)),
       steps=st.one_of(st.none(), st.integers(-10**20, 10**20)),
       seeds=st.one_of(st.none(), st.lists(st.integers(-5, 10**20), max_size=3).map(tuple)),
       budget=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),
       tuning=st.sampled_from(["rate", "fixed", "", "Rate", "ö"]),
       cube_seed=st.one_of(st.none(), st.integers(-10**20, 10**20)))
def test_collect_overrides_make_a_config_or_one_clear_error(policies, steps, seeds, budget, tuning, cube_seed):
    try:
        cfg = campaign_from(None, policies, steps, seeds, budget, tuning, cube_seed)
    except (ConfigError, PolicyLoadError, ValueError) as err:
        assert str(err) and "\n" not in str(err).strip()
        return
    assert isinstance(cfg, CampaignConfig) and cfg.steps > 0


KEYS = {
    "": ["name", "steps", "policies", "seeds", "cube_seed", "stepz"],
    "learner": ["learning_rate", "buffer_size", "batch_size", "gamma", "tau", "net_arch", "ent_coef", "lambda_f",
                "query_cost", "learnin_rate"],
    "query": ["budget_pct", "random_p", "patience", "cooldown", "progress", "window", "worsen_eps"],
    "env": ["max_attempts", "shaping_scale", "phase_steps", "hard_fraction"],
    "eval": ["every", "episodes", "seed"],
    "log": ["chunk_steps", "row_group_rows", "dense"],
}
toml_scalar = st.one_of(st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=True, allow_infinity=True),
                        st.booleans(), text, st.lists(st.one_of(st.integers(-10, 10**6), text), max_size=3))


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(_toml(v) for v in value) + "]"  # type: ignore[union-attr]


@FUZZ
@given(data=st.data())
def test_any_campaign_toml_is_a_config_or_one_clear_error(data, tmp_path_factory):
    lines, written = [], []
    for table in data.draw(st.lists(st.sampled_from(sorted(KEYS)), min_size=1, max_size=3, unique=True)):
        if table:
            lines.append(f"[{table}]")
        for key in data.draw(st.lists(st.sampled_from(KEYS[table]), max_size=3, unique=True)):
            value = data.draw(toml_scalar)
            lines.append(f"{key} = {_toml(value)}")
            written.append((table, key, value))
    path = tmp_path_factory.mktemp("toml-ü 中") / "campaign 😀.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    try:
        cfg = load_campaign(path)
    except ConfigError as err:
        assert str(err) and "\n" not in str(err).strip()
        return
    assert isinstance(cfg, CampaignConfig)
    for table, key, value in written:  # a config that loads holds exactly what the file said
        got = getattr(getattr(cfg, table) if table else cfg, key)
        assert list(got) == list(value) if isinstance(value, list) else got == value, (table, key, value, got)


VALID = {  # one valid value, not the default, for every key the fuzzer writes
    "": {"name": "mine", "steps": 1234, "policies": ["random", "sparq"], "seeds": [3, 4], "cube_seed": 7},
    "learner": {"learning_rate": 0.001, "batch_size": 64, "gamma": 0.9, "tau": 0.01, "net_arch": [32, 32],
                "ent_coef": "auto", "lambda_f": 0.5, "query_cost": 0.1, "buffer_size": 5000},
    "query": {"budget_pct": 20.0, "random_p": 0.3, "patience": 7, "cooldown": 2, "worsen_eps": 0.1},
    "env": {"max_attempts": 4, "shaping_scale": 0.5, "hard_fraction": 0.2},
    "eval": {"every": 100, "episodes": 10, "seed": 3},
    "log": {"chunk_steps": 100, "dense": True},
}


def test_a_valid_campaign_toml_loads_exactly_what_it_says(tmp_path):
    """The fuzzer's written-equals-loaded check, on a file whose every value is valid (random values seldom are)."""
    lines = []
    for table, values in VALID.items():
        if table:
            lines.append(f"[{table}]")
        lines += [f"{k} = {_toml(v)}" for k, v in values.items()]
    path = tmp_path / "mine.toml"
    path.write_text("\n".join(lines) + "\n")
    cfg = load_campaign(path)
    for table, values in VALID.items():
        for key, value in values.items():
            got = getattr(getattr(cfg, table) if table else cfg, key)
            assert (list(got) == value if isinstance(value, list) else got == value), (table, key, value, got)


def test_a_misspelt_key_is_an_error_naming_it(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[learner]\nlearnin_rate = 0.001\n")
    with pytest.raises(ConfigError, match="learnin_rate"):
        load_campaign(path)
    path.write_text("[learner]\nlearning_rate = nan\n")
    with pytest.raises(ConfigError, match="finite"):
        load_campaign(path)


def test_a_vanishing_budget_gives_a_config_not_an_overflow():
    """Found by the fuzz test above: a budget of 1.1e-308 % overflowed SPARQ's rate rule (100 / b is inf)."""
    cfg = campaign_from(None, None, None, None, 1.1125369292536007e-308, "rate", None)
    from sparq_replay.querying.tuning import COOLDOWN_CAP

    assert cfg.query.cooldown == COOLDOWN_CAP and cfg.query.random_p == 1.1125369292536007e-310
