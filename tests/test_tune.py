"""``tune``: the space parser's bad input, successive halving, and a tiny real study killed with SIGKILL and resumed
(real replay cells, real online runs, Optuna's real journal storage, the report in a real Chromium)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from sparq_replay import numerics
from sparq_replay.cli import app
from sparq_replay.config import load_campaign
from sparq_replay.faults import ENV
from sparq_replay.log.manifest import Manifest
from sparq_replay.log.reader import open_run
from sparq_replay.tune.confirm import halve, simulate_halving
from sparq_replay.tune.space import SpaceError, parse_space

from .conftest import TINY_TOML, console_script, script_env

runner = CliRunner()
SPACE = "patience=2:30, worsen_eps=0:0.2, progress=return|dist"


def test_the_space_reads_ranges_choices_logs_and_fixed_values():
    base = load_campaign(TINY_TOML)
    space = {p.name: p for p in parse_space("patience=2:30, worsen_eps=0:0.2, window=2:50:log, progress=return|dist, "
                                            "cooldown=3", base)}
    assert (space["patience"].kind, space["patience"].low, space["patience"].high) == ("int", 2, 30)
    assert space["worsen_eps"].kind == "float" and space["window"].log
    assert space["progress"].choices == ("return", "dist") and space["cooldown"].kind == "fixed"
    from sparq_replay.tune.optuna_study import distributions

    assert distributions(tuple(space.values()))["patience"].step == 1


@pytest.mark.parametrize(("text", "message"), [
    ("", "space` is empty"),
    ("patience", "is not name=low:high"),
    ("budget_pct=1:5", "not a tunable query setting"),
    ("nonsense=1:2", "not a tunable query setting"),
    ("patience=30:2", "low must be below high"),
    ("patience=1.5:3", "is not an integer"),
    ("worsen_eps=a:b", "is not a number"),
    ("patience=0:10", "patience must be >= 1"),
    ("progress=return|nowhere", "progress must be 'return' or 'dist'"),
    ("progress=1:2", "takes choices"),
    ("window=0:5:log", "a log range needs low > 0"),
    ("patience=2:30:lin", "low:high or low:high:log"),
    ("patience=2:4, patience=5:6", "names patience twice"),
    ("cooldown=3", "fixes every setting"),
    ("progress=dist|dist", "listed twice"),
])
def test_bad_spaces_are_one_line_and_exit_2(tiny_no_oracle_run, tmp_path, text, message):
    with pytest.raises(SpaceError, match=message):
        parse_space(text, load_campaign(TINY_TOML))
    r = runner.invoke(app, ["tune", "--log", str(tiny_no_oracle_run), "--space", text, "--out", str(tmp_path / "t"),
                            "--plan"])
    assert r.exit_code == 2 and message.replace("space`", "--space") in r.output  # the library's setting, the CLI's flag
    assert len(r.output.strip().splitlines()) == 1, r.output
    assert not (tmp_path / "t").exists()  # nothing written for bad input


@pytest.mark.parametrize(("args", "message"), [
    (["--policy", "random"], "tune a policy that decides when to ask"),
    (["--policy", "nobody"], "unknown query policy"),
    (["--budget", "120"], "budget"),
    (["--candidates", "0"], "--candidates must be >= 1"),
    (["--online-seeds", "1"], "--online-seeds must be >= 2"),
    (["--sampler", "grid"], "--sampler must be one of"),
    (["--screen", "maybe"], "--screen must be one of"),
    (["--pruner", "prior"], "--pruner prior plays the candidates in the replay's order: it needs --screen replay"),
    (["--rungs", "0.7,0.2"], "--rungs must be increasing"),
    (["--rungs", "1.5"], "--rungs must be increasing"),
])
def test_bad_study_options_are_one_line_and_exit_2(tiny_no_oracle_run, tmp_path, args, message):
    r = runner.invoke(app, ["tune", "--log", str(tiny_no_oracle_run), "--space", SPACE, "--out", str(tmp_path / "t"),
                            "--plan", *args])
    assert r.exit_code == 2 and message in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1, r.output


def test_the_plan_prints_its_cost_counts_reusable_runs_and_writes_nothing(tiny_no_oracle_run, tmp_path):
    out = tmp_path / "t"
    r = runner.invoke(app, ["tune", "--log", str(tiny_no_oracle_run), "--space", SPACE, "--out", str(out),
                            "--candidates", "3", "--replay-seeds", "2", "--online-seeds", "2", "--reuse",
                            str(tmp_path / "nothing-here"), "--screen", "replay", "--plan"], env={"COLUMNS": "250"})
    assert r.exit_code == 0, r.output
    said = " ".join(r.output.split())  # the note wraps at the console's width
    assert "tune: 10 replay cells" in said and "up to 10 online runs" in said  # (3 candidates + 2 references) × 2
    assert "0 of the references' already complete" in said
    assert not out.exists()
    # Without a screen (the default) no cell is made, and the note says which candidates go online instead.
    r = runner.invoke(app, ["tune", "--log", str(tiny_no_oracle_run), "--space", SPACE, "--out", str(out),
                            "--candidates", "3", "--online-top", "2", "--online-seeds", "2", "--plan"],
                      env={"COLUMNS": "250"})
    said = " ".join(r.output.split())
    assert r.exit_code == 0 and "no replay screen (--screen none: the first 2 candidates" in said, r.output
    assert "up to 8 online runs" in said and not out.exists()  # (2 candidates + 2 references) × 2


def test_a_study_folder_is_not_resumed_with_another_screen(tiny_no_oracle_run, tmp_path):
    """A screened study and an unscreened one keep their candidates in different Optuna studies: resuming one with
    the other --screen (the default changed from 'replay' to 'none') is refused, naming the setting."""
    from sparq_replay.log.record import RecordError, claim
    from sparq_replay.tune.plan import COMPARED, RECORD, TuneSettings, plan_tune

    screened, _, _ = plan_tune(tiny_no_oracle_run, tiny_no_oracle_run.parent, "sparq", 20.0, SPACE,
                               TuneSettings(screen="replay"))
    unscreened, _, _ = plan_tune(tiny_no_oracle_run, tiny_no_oracle_run.parent, "sparq", 20.0, SPACE)
    assert unscreened.screen == "none"
    claim(tmp_path, RECORD, screened.settings(), COMPARED, False, "a tuning study")
    with pytest.raises(RecordError, match="screen"):
        claim(tmp_path, RECORD, unscreened.settings(), COMPARED, False, "a tuning study")
    assert json.loads((tmp_path / RECORD).read_text())["screen"] == "replay"  # the record is left as it was


def test_another_studys_cells_of_the_same_log_are_linked_and_no_other_logs(tiny_no_oracle_run, tmp_path):
    """``--reuse`` of a tuning study folder: its finished cells of this log are hard-linked in (random's among
    them: the plan counts them), never over a cell here; a study of another log gives none (a cell's id carries
    every setting but the log), and neither does one made with other numerics (another machine's MKL path). Cell files
    stand in for finished cells: only their names and links are read."""
    from sparq_replay.tune.plan import RECORD, TuneSettings, plan_tune
    from sparq_replay.tune.screen import link_finished_cells, reference_cells
    from sparq_replay.tune.tables import cost_note

    plan, log, _ = plan_tune(tiny_no_oracle_run, tiny_no_oracle_run.parent, "sparq", 20.0, SPACE,
                             TuneSettings(candidates=3, replay_seeds=2, online_seeds=2, screen="replay"))
    random_cell = reference_cells(plan)[0].cell_id
    mine = f"{reference_cells(plan)[-1].cell_id}-qabc"  # a candidate's cell: the paper's id, its digest
    tables = ("queries", "curves", "frontier")
    studies = {}
    mine_numerics = numerics.numerics_label(numerics.here())
    for name, run_id, made in (("same", plan.log_run_id, mine_numerics), ("other", "another-log-s0", mine_numerics),
                               ("elsewhere", plan.log_run_id, mine_numerics.replace("COMPATIBLE", "AUTO"))):
        source = tmp_path / name
        (source / "cells").mkdir(parents=True)
        (source / RECORD).write_text(json.dumps({**plan.settings(), "log_run_id": run_id, "numerics": made}))
        for cell in (random_cell, mine, "always-b20-s0-e50x4"):
            for t in tables:
                (source / "cells" / f"{cell}.{t}.parquet").write_text(f"{name} {cell}")
        studies[name] = source
    here = tmp_path / "study"
    said = " ".join(cost_note(plan, log, here, (studies["same"], studies["other"])).split())
    assert "1 of the references' cells finished in --reuse" in said
    (here / "cells").mkdir(parents=True)
    for t in tables:
        (here / "cells" / f"{mine}.{t}.parquet").write_text("mine")
    assert link_finished_cells(studies["other"], here, plan) == 0
    assert link_finished_cells(studies["elsewhere"], here, plan) == 0
    assert link_finished_cells(studies["same"], here, plan) == 1  # always's cell is no cell of this study
    for t in tables:
        linked = f"{random_cell}.{t}.parquet"
        assert (here / "cells" / linked).stat().st_ino == (studies["same"] / "cells" / linked).stat().st_ino
        assert (here / "cells" / f"{mine}.{t}.parquet").read_text() == "mine"
    assert link_finished_cells(studies["same"], here, plan) == 0


def test_reused_online_runs_are_linked_only_where_their_settings_are_the_studys(tiny_no_oracle_run, tmp_path):
    """``--reuse`` of online runs: a folder of the online layout names a reference's run by its arm, budget and
    seed only, so another log's random run sits at the very path of this study's; it must not be linked (the study
    would then refuse to collect over it, after every candidate's runs). The same run of this log is linked, never
    over a run here. Manifests stand in for finished runs: ``finished`` reads only the manifest's status, policy and
    settings, and a real run of each would cost minutes for nothing this test reads."""
    import dataclasses

    from sparq_replay.config import to_dict
    from sparq_replay.online.runs import link_finished_runs
    from sparq_replay.tune.confirm import references, runs_of
    from sparq_replay.tune.plan import TuneSettings, plan_tune
    from sparq_replay.tune.tables import ready_runs

    plan, log, _ = plan_tune(tiny_no_oracle_run, tiny_no_oracle_run.parent, "sparq", 20.0, SPACE,
                             TuneSettings(candidates=3, replay_seeds=2, online_seeds=2))
    here = tmp_path / "study"
    wanted = [r for a in references(plan) for r in runs_of(plan, log, here, a)]
    assert len(wanted) == 4  # random and the paper's settings at 2 seeds

    def finished_at(source: Path, run, config) -> Path:
        target = source / run.run_dir.relative_to(here.resolve())
        target.mkdir(parents=True)
        Manifest(run_id=target.name, policy=run.policy, seed=run.seed, steps_target=config.steps,
                 config=to_dict(config), status="complete", steps_done=config.steps,
                 platform=numerics.here()).save(target)
        return target

    other, same = tmp_path / "other-log", tmp_path / "same-log"
    for run in wanted:  # another log: the cubes of another seed, every path the same
        finished_at(other, run, dataclasses.replace(run.config, cube_seed=run.config.cube_seed + 1))
    mine = finished_at(same, wanted[0], wanted[0].config)
    assert ready_runs(plan, log, here, (other,)) == 0
    assert link_finished_runs(wanted, here, (other,)) == 0 and not (here / "online").exists()
    assert ready_runs(plan, log, here, (other, same)) == 1
    assert link_finished_runs(wanted, here, (other, same)) == 1
    assert (wanted[0].run_dir / "manifest.json").stat().st_ino == (mine / "manifest.json").stat().st_ino
    assert not any(r.run_dir.exists() for r in wanted[1:])
    assert link_finished_runs(wanted, here, (other, same)) == 0  # there already: never over it


def test_successive_halving_keeps_the_best_share_and_counts_its_steps():
    assert halve({0: 0.2, 1: 0.9, 2: 0.5, 3: 0.9}, 2) == {1, 3}
    assert halve({0: 0.2, 1: 0.9, 2: 0.5}, 2) == {1, 2}  # ceil(3 / 2)
    assert halve({0: float("nan"), 1: 0.1}, 2) == {1}
    assert halve({4: 0.3}, 3) == {4}
    curves = {0: [0.1, 0.2, 0.9], 1: [0.5, 0.6, 0.4], 2: [0.4, 0.7, 0.8], 3: [0.0, 0.0, 0.0]}
    pick, spent = simulate_halving(curves, 2, [100, 200, 300], runs_per_candidate=2)
    # rung 1 keeps 1 and 2 (0 and 3 stop at 100 steps), rung 2 keeps 2 (1 stops at 200), 2 runs to 300.
    assert pick == 2 and spent == 2 * (2 * 100 + 1 * 200 + 1 * 300)


def test_the_screen_is_judged_by_rhos_interval():
    from sparq_replay.tune.measure import screen_ranks

    nan = float("nan")
    assert [screen_ranks(*c) for c in ((0.1, 0.9), (-0.2, 0.8), (-0.9, -0.1), (nan, nan))] == \
        ["yes", "no", "inverted", "unmeasured"]


def test_the_screened_halving_counts_the_runs_it_saves_against_the_online_only_one():
    from types import SimpleNamespace

    from sparq_replay.tune.measure import screened_halving

    curves = {c: [v, v, v] for c, v in enumerate([0.1, 0.5, 0.9, 0.3, 0.7, 0.2])}
    rows = [{"candidate": c, "replay": r} for c, r in enumerate([0.9, 0.8, 0.1, 0.7, 0.6, 0.0])]
    plan = SimpleNamespace(reduction=2, online_seeds=2)
    only = {"pick": 2, "steps": 2 * (3 * 100 + 1 * 200 + 2 * 300), "pick_online": 0.9}
    found = {"online_only_halving": only,
             "cost": {"online_core_seconds": 3600.0, "online_steps": 36_000, "replay_core_seconds": 360.0}}
    got = screened_halving(rows, curves, plan, [100, 200, 300], found)  # type: ignore[arg-type]
    # the replay's top 4 are 0, 1, 3, 4; halving keeps 1 and 4 at rung 1, then 4: it misses 2, the online best.
    assert got["top"] == [0, 1, 3, 4] and got["pick"] == 4
    assert got["regret"] == pytest.approx(0.2) and got["online_only_regret"] == 0.0
    assert got["steps"] == 2 * (2 * 100 + 1 * 200 + 1 * 300)
    assert got["runs_saved"] == pytest.approx((2200 - 1400) / 300)
    assert got["core_hours_saved"] == pytest.approx((800 * 0.1 - 360) / 3600)


def _study_cmd(log: Path, out: Path) -> list[str]:
    return [*console_script(), "tune", "--log", str(log), "--policy", "sparq", "--budget", "20", "--space", SPACE,
            "--candidates", "3", "--replay-seeds", "2", "--online-top", "2", "--online-seeds", "2", "--rungs", "0.5",
            "--eval-episodes", "2", "--screen", "replay", "--jobs", "2", "--out", str(out), "--format", "json"]


def test_a_tiny_study_killed_and_resumed_ends_with_nothing_lost(short_no_oracle_run, tmp_path):
    """Killed (SIGKILL, by the fail point) between its first rung's values reported to Optuna and the halving
    that judges them, with every run paused at the rung; resumed with the same command."""
    out = tmp_path / "study"
    cmd = _study_cmd(short_no_oracle_run, out)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**script_env(), ENV: "tune-rung:1"}, start_new_session=True)
    try:
        deadline = time.time() + 300
        while time.time() < deadline and not list((out / "cells").glob("*.frontier.parquet")):
            time.sleep(0.2)
        # One writer a folder: a second study on it while the first runs (its screen) is refused, in one line. The
        # first is held (SIGSTOP) meanwhile: else it could reach its fail point, and free the folder, before the
        # second has started (seen in a suite run with both cores busy).
        # The second runs in this process (the same command line; a process of its own would spend ~10 s of the
        # suite importing what this one has).
        os.killpg(proc.pid, signal.SIGSTOP)
        try:
            second = runner.invoke(app, cmd[len(console_script()):])
        finally:
            os.killpg(proc.pid, signal.SIGCONT)
        assert second.exit_code == 2 and "another sparq-replay process" in second.output, second.output
        assert proc.wait(timeout=300) == -signal.SIGKILL, "the study never reached its first rung's fail point"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # its pool's workers too (they also end with their driver)
    cells = {p.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*.frontier.parquet")}
    assert len(cells) == 10, "the replay screen (3 candidates + 2 references, 2 seeds) was not done before the kill"
    assert not (out / "candidates.parquet").exists()
    paused = {m.parent: Manifest.load(m.parent) for m in (out / "online").rglob("manifest.json")}
    assert len(paused) == 8 and {m.status for m in paused.values()} == {"paused"}
    assert all(40 <= m.steps_done < 80 for m in paused.values())  # at their first checkpoint past the rung

    # The same command resumes it, here in the test's process (the kill needed a process of its own; the resume
    # does not, and a fresh one spends ~10 s importing torch and starting its workers' fork server).
    done = runner.invoke(app, cmd[len(console_script()):])
    assert done.exit_code == 0, done.output[-2000:]
    # Resumed: the cells finished before the kill were read, not made again; each paused run went on from its
    # checkpoint at the rung, every step once.
    assert {p.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*.frontier.parquet")} == cells
    for run_dir in paused:
        steps = open_run(run_dir).read("steps").column("step").to_pylist()
        assert sorted(steps) == list(range(80)), run_dir  # the pruned candidate's too: checked to the end
    rows = pq.read_table(out / "candidates.parquet").to_pylist()
    assert sorted(r["candidate"] for r in rows) == [-2, -1, 0, 1, 2]
    confirmed = [r for r in rows if r["candidate"] >= 0 and r["confirmed"]]
    assert len(confirmed) == 2
    # The two confirmed are the replay's best two (ties: the earlier candidate).
    ranked = sorted((r for r in rows if r["candidate"] >= 0), key=lambda r: (-r["replay"], r["candidate"]))
    assert {r["candidate"] for r in confirmed} == {r["candidate"] for r in ranked[:2]}
    # Halving at the one rung keeps one of two; the pruned one is run to the end anyway (--check-pruned 1).
    assert sorted(r["pruned_at"] for r in confirmed) == [0, 1]
    assert all(r["online_complete"] for r in confirmed) and sum(r["checked"] for r in confirmed) == 1
    summary = json.loads((out / "tune-summary.json").read_text())
    assert summary["cost"]["replay_cells"] == 10 and summary["cost"]["online_runs"] == 8
    assert 0 < summary["cost"]["pruner_saved_steps"] < 2 * 80
    assert summary["best"]["exploratory"] is True
    printed = json.loads(done.stdout)
    assert {r["candidate"] for r in printed} == {-2, -1, 0, 1, 2}

    # Optuna's own storage holds the two studies, every trial finished.
    import optuna

    from sparq_replay.tune.study import storage_of

    storage = storage_of(out)
    replay = optuna.load_study(study_name="replay", storage=storage)
    assert [t.state.name for t in replay.trials] == ["COMPLETE"] * 3
    online = optuna.load_study(study_name="online", storage=storage)
    assert sorted(t.state.name for t in online.trials) == ["COMPLETE", "PRUNED"]
    assert all(1 in t.intermediate_values for t in online.trials)

    # The default pipeline (--screen none) on the same log and seeds, --reuse of this study: the candidate asked goes
    # online unscreened beside the references; every run it needs that the study holds with its settings is linked
    # (hard links, not run again), and no replay cell is made. In this process, one worker.
    unscreened = tmp_path / "unscreened"
    r = runner.invoke(app, ["tune", "--log", str(short_no_oracle_run), "--policy", "sparq", "--budget", "20",
                            "--space", SPACE, "--candidates", "1", "--online-top", "0", "--online-seeds", "2",
                            "--pruner", "none", "--eval-episodes", "2", "--jobs", "1", "--reuse", str(out),
                            "--out", str(unscreened), "--format", "json"])
    assert r.exit_code == 0, r.output[-2000:]
    assert not list(unscreened.glob("replay/*.parquet"))
    rows = {row["candidate"]: row for row in pq.read_table(unscreened / "candidates.parquet").to_pylist()}
    assert sorted(rows) == [-2, -1, 0] and rows[0]["online_complete"] and math.isnan(rows[0]["replay"])
    summary = json.loads((unscreened / "tune-summary.json").read_text())
    assert summary["cost"]["replay_cells"] == 0 and summary["cost"]["online_runs"] == 6 and math.isnan(summary["rho"])
    references_runs = sorted((unscreened / "online" / "log").glob("*/*"))
    assert len(references_runs) == 4
    for run_dir in references_runs:  # random's and the paper's settings' runs at 2 seeds: the study's own files
        twin = out / run_dir.relative_to(unscreened)
        assert (run_dir / "manifest.json").stat().st_ino == (twin / "manifest.json").stat().st_ino, run_dir

    # The prior halving (--pruner prior) on the same log and seeds, --reuse of this study (its cells and finished
    # runs linked): the three candidates one at a time in the replay's order; ceil(3 / 2) = 2 go past the one
    # rung, the third is pruned there (no check of pruned candidates).
    prior = tmp_path / "prior"
    r = runner.invoke(app, ["tune", "--log", str(short_no_oracle_run), "--policy", "sparq", "--budget", "20",
                            "--space", SPACE, "--candidates", "3", "--replay-seeds", "2", "--online-top", "0",
                            "--online-seeds", "2", "--rungs", "0.5", "--eval-episodes", "2", "--screen", "replay",
                            "--pruner", "prior", "--check-pruned", "0", "--jobs", "1", "--reuse", str(out),
                            "--out", str(prior), "--format", "json"])
    assert r.exit_code == 0, r.output[-2000:]
    linked = list((prior / "cells").glob("*.parquet"))
    assert len(linked) == 30 and all(p.stat().st_ino == (out / "cells" / p.name).stat().st_ino for p in linked)
    rows = {row["candidate"]: row for row in pq.read_table(prior / "candidates.parquet").to_pylist()}
    assert sorted(rows[c]["pruned_at"] for c in (0, 1, 2)) == [0, 0, 1]
    assert sum(rows[c]["online_complete"] for c in (0, 1, 2)) == 2
    dropped = next(c for c in (0, 1, 2) if rows[c]["pruned_at"])
    kept = [c for c in (0, 1, 2) if c != dropped]
    # Pruned on its online value at the rung: below both that went on (they were measured there too).
    rung = {t.user_attrs["candidate"]: t.intermediate_values[1]
            for t in optuna.load_study(study_name="online", storage=storage_of(prior)).trials}
    assert all(rung[dropped] <= rung[c] for c in kept)
    summary = json.loads((prior / "tune-summary.json").read_text())
    assert summary["plan"]["pruner"] == "prior" and 0 < summary["cost"]["pruner_saved_steps"] <= 2 * 40

    # The report opens offline in a real browser, both panels drawn.
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("Chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    dom = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                          "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=5000",
                          "--dump-dom", (out / "tune.html").as_uri()], capture_output=True, text=True,
                         timeout=120).stdout
    assert dom.count("<svg") >= 1 and "replay against online" in dom and "the search" in dom
    assert "http://" not in dom.replace("http://www.w3.org", "")


def test_the_uncertainty_gates_settings_are_a_space_and_change_its_queries():
    """The gate's three settings are query settings like SPARQ's, so ``tune --policy uncertainty`` searches them;
    a gate of a higher rate scale and a shorter warm-up asks more often on the same disagreements."""
    import numpy as np

    from sparq_replay.config import QueryConfig
    from sparq_replay.querying.base import Decision
    from sparq_replay.querying.offline import Uncertainty

    space = {p.name: p for p in parse_space("gate_history=100:2000, gate_warmup=10:100, gate_rate_scale=0.5:2:log",
                                            load_campaign(TINY_TOML))}
    assert space["gate_history"].kind == "int" and space["gate_rate_scale"].log
    with pytest.raises(SpaceError, match="gate_warmup"):
        parse_space("gate_warmup=10:5000", load_campaign(TINY_TOML))

    class Ctx:  # the gate reads the disagreement alone (a stand-in for a StepContext)
        def __init__(self, gap: float) -> None:
            self.diagnostics = type("D", (), {"q_gap": gap})()

    gaps = np.random.default_rng(0).random(400)

    def asks(**settings: float) -> int:
        gate = Uncertainty(QueryConfig(budget_pct=10.0, **settings))
        gate.reset(np.random.default_rng(0))
        decisions: list[Decision] = [gate.decide(Ctx(float(g))) for g in gaps]
        return sum(d.query for d in decisions)

    base, eager = asks(), asks(gate_rate_scale=2.0, gate_warmup=10)
    assert 0 < base < eager


def test_no_verdict_is_read_from_two_paired_seeds():
    """Two equal differences give a t interval of zero width; a verdict needs three paired seeds."""
    from sparq_replay.tune.measure import _paired

    two = _paired({1: 0.74, 2: 0.74}, {1: 0.675, 2: 0.675})
    assert two["low"] == two["high"] and two["verdict"] == "too few seeds"
    three = _paired({1: 0.9, 2: 0.92, 3: 0.95}, {1: 0.6, 2: 0.61, 3: 0.66})
    assert three["verdict"].startswith("better") and three["seeds"] == 3


def test_the_screen_replays_in_the_mode_asked(tiny_no_oracle_run):
    from sparq_replay.replay.terms import ReplayMode
    from sparq_replay.tune.plan import TuneError, TuneSettings, plan_tune
    from sparq_replay.tune.screen import cells_of

    plan, _, _ = plan_tune(tiny_no_oracle_run, tiny_no_oracle_run.parent, "sparq", 20.0, SPACE,
                           TuneSettings(screen="replay", replay="chain"))
    assert {c.replay for c in cells_of(plan, "sparq", ())} == {ReplayMode.CHAIN} and "replay" in plan.settings()
    with pytest.raises(TuneError, match="replay"):
        plan_tune(tiny_no_oracle_run, tiny_no_oracle_run.parent, "sparq", 20.0, SPACE,
                  TuneSettings(replay="chain-physics"))
