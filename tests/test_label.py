"""A person answers the queries: the picture's pixel-to-world map, the answer table, the server (a real uvicorn
process, driven by a real headless Chromium through Debian's chromium-driver), relabel and the teacher model."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tomllib
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sparq_replay.cli import app
from sparq_replay.config import OracleConfig, from_dict
from sparq_replay.label.answers import AnswerTable, read_answers
from sparq_replay.label.picture import Picture, Renderer
from sparq_replay.label.relabel import relabel
from sparq_replay.label.session import LabelSession, Refused, asked_steps
from sparq_replay.log.check import check_paths
from sparq_replay.log.reader import LogError
from sparq_replay.replay.stream import load_replay_log
from sparq_replay.sim.env import AttemptState
from sparq_replay.sim.task import to_normalised

runner = CliRunner()


@pytest.fixture
def log_copy(tiny_no_oracle_run: Path, tmp_path: Path) -> Path:
    """The session's tiny no_oracle log, copied: labelling writes into the run."""
    target = tmp_path / "runs" / tiny_no_oracle_run.name
    shutil.copytree(tiny_no_oracle_run, target)
    return target


def test_a_click_on_the_cubes_pixels_maps_back_to_the_cube():
    """The renderer's own segmentation mask: the cube's pixels are centred where to_pixel puts the cube (within
    2 px = 1.7 mm), and to_world inverts to_pixel."""
    r = Renderer()
    try:
        for pose in [(0.42, 0.08, 0.3), (0.65, -0.15, 1.0), (0.35, 0.15, 0.0), (0.5, 0.0, 0.7)]:
            _, seg = r.render(AttemptState(0, 1, pose, (0.5, 0.0)))
            rows, cols = np.nonzero(r.cube_mask(seg))
            assert len(rows) > 1000
            col, row = r.picture.to_pixel(*pose[:2])
            assert abs(cols.mean() + 0.5 - col) < 2 and abs(rows.mean() + 0.5 - row) < 2
            assert r.picture.to_world(col, row) == pytest.approx(pose[:2], abs=1e-12)
    finally:
        r.close()
    p = Picture()
    assert p.to_world(0, 0) == pytest.approx((0.70, 0.20)) and p.to_world(p.size, p.size) == pytest.approx((0.30, -0.20))


def test_the_aim_cross_is_drawn_only_after_a_first_attempt(tiny_no_oracle_run):
    import io

    from PIL import Image

    log = load_replay_log(tiny_no_oracle_run)
    renderer = Renderer(Picture())
    try:
        blue = []
        for attempt in (0, 1):
            i = int(np.flatnonzero(log.t == attempt)[0])
            state = log.state(i)
            rgb = np.asarray(Image.open(io.BytesIO(renderer.png(state))).convert("RGB"))
            blue.append(int(np.all(rgb == (30, 90, 220), axis=2).sum()))
    finally:
        renderer.close()
    assert blue[0] == 0 and blue[1] > 10


def test_asked_steps():
    assert asked_steps(10) == list(range(10)) and asked_steps(10, every=4) == [0, 4, 8]
    s = asked_steps(100, sample=5, seed=3)
    assert s == sorted(s) and len(set(s)) == 5 and s == asked_steps(100, sample=5, seed=3)
    with pytest.raises(ValueError):
        asked_steps(10, sample=11)


def test_the_session_stores_answers_and_refuses_what_it_must_without_change(log_copy):
    s = LabelSession(log_copy, every=2, who="tester")
    try:
        first = s.next_step()
        assert first == 0 and s.question()["asked"] == 120
        col, row = s.picture.to_pixel(*s.log.cube_pose[0, :2])
        s.answer(0, col, row, 2.0)
        s.abstain(2, 1.0)
        before = [p.name for p in (log_copy / "human" / "answers").iterdir()]
        for call, status in [(lambda: s.answer(1, 10, 10, 1.0), 404), (lambda: s.answer(0, 10, 10, 1.0), 409),
                             (lambda: s.answer(4, -3, 10, 1.0), 422), (lambda: s.answer(4, 10, 10, -1.0), 422),
                             (lambda: s.png(3), 404)]:
            with pytest.raises(Refused) as err:
                call()
            assert err.value.status == status
        assert [p.name for p in (log_copy / "human" / "answers").iterdir()] == before
        s.undo()
        assert s.next_step() == 2 and set(s.table.effective()) == {0}
        a = s.table.effective()[0]
        assert (a.x_m, a.y_m) == pytest.approx(tuple(s.log.cube_pose[0, :2]), abs=1e-9)
        assert (a.ax, a.ay) == pytest.approx(tuple(to_normalised(*s.log.cube_pose[0, :2])), abs=1e-6)
        assert s.png(0)[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        s.close()
    with pytest.raises(ValueError, match="asks other steps"):
        LabelSession(log_copy, every=3)
    assert check_paths([log_copy]).sound


def _oracle_columns(log_dir: Path) -> dict[str, list]:
    steps = load_replay_log(log_dir).run.read("steps").sort_by("step")
    return {c: steps.column(c).to_pylist() for c in steps.column_names if c.startswith("oracle_")}


def _oracle_answers(run_dir: Path, log, steps) -> None:
    """The scripted oracle's logged answers at ``steps``, written as a person's into ``run_dir``'s answer table."""
    table = AnswerTable(run_dir)
    for i in steps:
        table.append({"step": i, "kind": "answer", "abstained": False, "ax": float(log.oracle.action[i, 0]),
                      "ay": float(log.oracle.action[i, 1]), "who": "oracle", "seconds": 0.0})


def test_relabel_with_the_scripted_oracles_answers_reproduces_its_branch_bit_for_bit(log_copy, tmp_path):
    log = load_replay_log(log_copy)
    _oracle_answers(log_copy, log, range(log.steps))
    out = tmp_path / "runs" / "tiny-human"
    m = relabel(log_copy, out)
    assert m.source["log"] == log.run.manifest.run_id and m.source["answered"] == log.steps
    assert _oracle_columns(out) == _oracle_columns(log_copy)
    assert check_paths([out]).sound
    back = load_replay_log(out)
    assert np.array_equal(back.learner.reward, log.learner.reward) and np.array_equal(back.obs, log.obs)
    with pytest.raises(LogError, match="never writes over"):
        relabel(log_copy, out)
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.walk import walk_cells

    rows = [walk_cells([CellSpec("random", 20.0, 0, str(d), curve_points=1, eval_episodes=2)], load_replay_log(d))[0][0]
            .row for d in (log_copy, out)]  # the frontier takes it as any log: the same cell, bit for bit
    assert {k: v for k, v in rows[0].items() if k not in ("log_run_id", "wall_time")} == {
        k: v for k, v in rows[1].items() if k not in ("log_run_id", "wall_time")}


def _chain_row(log_dir: Path) -> dict:
    from sparq_replay.replay.cell import CellSpec
    from sparq_replay.replay.walk import walk_cells

    spec = CellSpec("random", 30.0, 1, str(log_dir), curve_points=1, eval_episodes=2, replay="chain",
                    attempt_draws=300)
    return walk_cells([spec], load_replay_log(log_dir))[0][0].row


def test_a_chain_on_a_relabelled_log_asks_the_person_where_they_saw_its_state_and_the_model_elsewhere(
        log_copy, tmp_path):
    """The scripted oracle's answers at every step, as a person's: where a chain cell's state is one the person saw
    the person answers, elsewhere the teacher model measured from those answers (here no noise, no mistake, no
    abstention: the scripted oracle itself), so the cell is the chain cell of the original log, bit for bit, and
    its row counts the labels from each. (300 attempt draws, as tests/test_chain.py: a model good enough to walk on.)"""
    log = load_replay_log(log_copy)
    _oracle_answers(log_copy, log, range(log.steps))
    out = tmp_path / "runs" / "tiny-human"
    m = relabel(log_copy, out)
    assert m.source["asked"] == [[0, log.steps - 1]]
    assert m.source["teacher_model"]["noise_std"] == 0.0 and m.source["teacher_model"]["mistake_rate"] == 0.0
    original, person = _chain_row(log_copy), _chain_row(out)
    assert "labels_from_person" not in original
    assert person["labels_from_person"] > 0 and person["labels_from_teacher_model"] > 0
    assert person["labels_from_person"] + person["labels_from_teacher_model"] == person["queries_used"]
    same = ("log_run_id", "wall_time", "labels_from_person", "labels_from_teacher_model")
    assert {k: v for k, v in original.items() if k not in same} == {k: v for k, v in person.items() if k not in same}

    # A person shown only the first 20 steps: every label past their episodes is the model's.
    other = log_copy.parent.parent / "partial" / log_copy.name
    shutil.copytree(log_copy, other)
    shutil.rmtree(other / "human")
    _oracle_answers(other, log, range(20))
    partial = tmp_path / "runs" / "tiny-partial"
    assert relabel(other, partial).source["asked"] == [[0, 19]]
    row = _chain_row(partial)
    assert row["labels_from_teacher_model"] > row["labels_from_person"] >= 0
    import pyarrow as pa

    from sparq_replay.report.notes import labels_note

    said = labels_note(pa.Table.from_pylist([row, row]))  # what `frontier` prints under its tables
    assert said is not None and f"{2 * row['labels_from_teacher_model']:,} the teacher model's" in said
    assert labels_note(pa.Table.from_pylist([original])) is None

    # A log relabelled before the teacher model was recorded is refused in one line, not guessed at.
    from sparq_replay.replay.chain_teacher import ChainTeachers

    old = load_replay_log(partial)
    old.run.manifest.source.pop("teacher_model")
    with pytest.raises(LogError, match="relabelled by an older sparq-replay"):
        ChainTeachers([], old)


def test_a_wrong_answer_is_data_and_its_branch_fails_and_the_teacher_says_so(log_copy, tmp_path):
    log = load_replay_log(log_copy)
    table = AnswerTable(log_copy)
    p = Picture()
    corner = p.to_world(2, 2)  # the far left corner: no cube spawns there
    for i in range(0, 40):
        x, y = (corner if i % 4 == 0 else (log.cube_pose[i, 0] + 0.004, log.cube_pose[i, 1] - 0.002))
        a = to_normalised(x, y)
        table.append({"step": i, "kind": "abstain" if i % 10 == 9 else "answer", "abstained": i % 10 == 9,
                      "ax": float(a[0]), "ay": float(a[1]), "x_m": x, "y_m": y, "who": "t", "seconds": 1.5})
    out = tmp_path / "runs" / "tiny-human"
    relabel(log_copy, out)
    back = load_replay_log(out)
    assert not back.oracle.success[[0, 4, 8]].any()
    assert back.abstained[9] and back.abstained[39] and back.abstained[40:].all()
    result = runner.invoke(app, ["teacher", str(out)])
    assert result.exit_code == 0, result.output
    measures = json.loads(result.stdout)
    assert measures["given"] == 36 and measures["abstained"] == 4
    assert measures["mistake_share"] == pytest.approx(10 / 36)
    good = measures["offset_sd_m"]
    assert good[0] > 0
    config = tomllib.loads((tmp_path / "runs" / "tiny-human.teacher.toml").read_text())
    o = from_dict(OracleConfig, config["oracle"])
    assert o.abstain_rate == pytest.approx(0.1) and o.mistake_rate == pytest.approx(10 / 36, rel=1e-5)
    assert o.noise_std == pytest.approx(0.0, abs=1e-4)  # the good answers are one fixed offset: no spread
    assert runner.invoke(app, ["teacher", str(out)]).exit_code == 2  # its config exists: never overwritten


def test_relabel_refuses_a_log_whose_teacher_ran(tiny_run, tmp_path):
    target = tmp_path / tiny_run.name
    shutil.copytree(tiny_run, target)
    with pytest.raises(LogError, match="executed its teacher"):
        relabel(target, tmp_path / "out")


# -- the server, a real process ------------------------------------------------------------------------------
class Server:
    """``sparq-replay label`` on a free port of 127.0.0.1, stopped (or killed) by the test."""

    def __init__(self, log_dir: Path, *extra: str) -> None:
        exe = Path(sys.executable).with_name("sparq-replay")
        self.proc = subprocess.Popen([str(exe), "label", "--log", str(log_dir), "--port", "0", *extra],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env={**os.environ, "COLUMNS": "300"})
        line = self.proc.stdout.readline()
        match = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=(\S+)", line)
        assert match, line + self.proc.stderr.read()
        self.base, self.token, self.url = f"http://127.0.0.1:{match[1]}", match[2], line.strip()

    def call(self, path: str, body: object = None, token: str | None = None) -> tuple[int, dict]:
        token = self.token if token is None else token
        data = None if body is None else (body if isinstance(body, bytes) else json.dumps(body).encode())
        req = urllib.request.Request(f"{self.base}{path}?token={token}", data=data,
                                     method="POST" if data is not None or path == "/api/undo" else "GET",
                                     headers={"Content-Type": "application/json"} if data is not None else {})
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as err:
            return err.code, json.loads(err.read())

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            self.proc.wait(timeout=30)
        self.proc.stdout.close()
        self.proc.stderr.close()


    def raw(self, method: str, path: str, body: bytes = b"", headers: dict[str, str] | None = None,
            token: str | None = None) -> tuple[int, dict[str, str], bytes]:
        """A request with exactly these headers (``http.client``): status, headers, body."""
        import http.client

        port = int(self.base.rsplit(":", 1)[1])
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        sep = "&" if "?" in path else "?"
        try:
            conn.putrequest(method, f"{path}{sep}token={self.token if token is None else token}", skip_host=True)
            for k, v in {"Host": f"127.0.0.1:{port}", "Content-Length": str(len(body)), **(headers or {})}.items():
                conn.putheader(k, v)
            conn.endheaders()
            try:
                conn.send(body)
            except (BrokenPipeError, ConnectionResetError):
                pass  # the server answered before the whole body was sent (a body over its limit)
            r = conn.getresponse()
            return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
        finally:
            conn.close()


JSON = {"Content-Type": "application/json"}


def test_the_page_refuses_bad_requests_with_a_4xx_in_json_and_keeps_the_table(log_copy):
    """The probes of an audit: huge integers, deep nesting, oversized bodies, a click one past the last pixel, a
    foreign Host or Origin, a text/plain post, unknown routes and methods; each gets its 4xx and a JSON reason,
    and the answer table's files are unchanged. Every response carries the security headers."""
    server = Server(log_copy, "--every", "3")
    try:
        status, headers, _ = server.raw("GET", "/api/question")
        assert status == 200
        for name, value in (("content-security-policy", "frame-ancestors 'none'"), ("x-frame-options", "DENY"),
                            ("referrer-policy", "no-referrer"), ("cache-control", "no-store")):
            assert value in headers.get(name, ""), name
        status, _, _ = server.raw("POST", "/api/answer", json.dumps({"step": 0, "col": 5.0, "row": 5.0,
                                                                      "seconds": 1.0}).encode(), JSON)
        assert status == 200  # one real answer, so the table has a file to keep unchanged
        chunks = {p.name: p.read_bytes() for p in (log_copy / "human" / "answers").iterdir()}
        answer = {"step": 3, "col": 10.0, "row": 10.0, "seconds": 1.0}
        probes = [
            ("POST", "/api/answer", ('{"step": 3, "col": ' + "9" * 4000 + ', "row": 1, "seconds": 1}').encode(), JSON, 400),
            ("POST", "/api/answer", ('{"step": ' + "9" * 5000 + "}").encode(), JSON, 413),
            ("POST", "/api/answer", b"[" * 2000 + b"]" * 2000, JSON, 400),
            ("POST", "/api/answer", b'{"step": 3, "seconds": NaN}', JSON, 400),
            ("POST", "/api/answer", json.dumps({**answer, "pad": "x" * 70_000}).encode(), JSON, 413),
            ("POST", "/api/answer", json.dumps({**answer, "col": 480.0}).encode(), JSON, 422),
            ("POST", "/api/answer", json.dumps(answer).encode(), {**JSON, "Host": "evil.example"}, 403),
            ("POST", "/api/answer", json.dumps(answer).encode(), {**JSON, "Origin": "http://evil.example"}, 403),
            ("POST", "/api/answer", json.dumps(answer).encode(), {"Content-Type": "text/plain"}, 415),
            ("GET", "/api/picture/" + "9" * 5000 + ".png", b"", {}, 400),
            ("GET", "/nope", b"", {}, 404), ("GET", "/api/answer", b"", {}, 405), ("GET", "/api/question/", b"", {}, 404),
        ]
        for method, path, body, extra, want in probes:
            status, headers, text = server.raw(method, path, body, extra)
            assert status == want, (path, body[:40], extra, status, text[:200])
            assert json.loads(text)["error"] and headers.get("x-frame-options") == "DENY", (path, text[:200])
        assert {p.name: p.read_bytes() for p in (log_copy / "human" / "answers").iterdir()} == chunks
        status, headers, text = server.raw("GET", "/", token="stale")
        assert status == 403 and b"earlier" in text and headers["content-type"].startswith("text/html")
    finally:
        server.stop()


def test_a_killed_server_loses_no_acknowledged_answer_and_resumes_at_the_next(log_copy):
    server = Server(log_copy, "--every", "3")
    try:
        n = 7
        for k in range(n):
            status, q = server.call("/api/question")
            assert status == 200 and q["step"] == 3 * k and q["answered"] == k
            status, reply = server.call("/api/answer", {"step": q["step"], "col": 100.0 + k, "row": 200.0,
                                                        "seconds": 0.5})
            assert status == 200 and reply["seq"] == k
    finally:
        server.stop(signal.SIGKILL)
    assert len(read_answers(log_copy)) == n and check_paths([log_copy]).sound
    again = Server(log_copy, "--every", "3")
    try:
        status, q = again.call("/api/question")
        assert status == 200 and q["step"] == 3 * n and q["answered"] == n
        chunks = sorted((log_copy / "human" / "answers").iterdir())
        for path, body, token, want in [
            ("/api/question", None, "", 403), ("/api/question", None, "wrong", 403),
            ("/api/answer", {"step": 1, "col": 10.0, "row": 10.0, "seconds": 1.0}, None, 404),  # not asked
            ("/api/answer", {"step": 0, "col": 10.0, "row": 10.0, "seconds": 1.0}, None, 409),  # answered
            ("/api/answer", {"step": 3 * n, "col": 480.0, "row": 10.0, "seconds": 1.0}, None, 422),  # one past
            ("/api/answer", b"{not json", None, 400), ("/api/answer", {"step": "x", "seconds": 1}, None, 400),
            ("/api/answer", {"step": 3 * n, "col": 10.0, "row": 10.0, "seconds": 1.0}, "wrong", 403),
        ]:
            status, reply = again.call(path, body, token)
            assert status == want and reply["error"], (path, body, status, reply)
        assert sorted((log_copy / "human" / "answers").iterdir()) == chunks
        assert again.call("/api/picture/1.png")[0] == 404
    finally:
        again.stop()
    result = runner.invoke(app, ["label", "--log", str(log_copy), "--every", "2"])
    assert result.exit_code == 2 and "asks other steps" in result.output


def _browser(tmp_path: Path):
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        pytest.skip("chromium and chromium-driver are not installed (Debian packages; .ci/run installs them)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=900,1000",
                f"--user-data-dir={tmp_path / 'profile'}"):
        opts.add_argument(arg)
    return webdriver.Chrome(service=Service(driver), options=opts)


def test_in_a_real_browser_a_click_on_the_cube_stores_the_cube_and_a_click_elsewhere_is_kept(log_copy, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    log = load_replay_log(log_copy)
    server = Server(log_copy, "--every", "5")
    driver = _browser(tmp_path)
    try:
        driver.get(server.url)
        wait = WebDriverWait(driver, 30)
        pic = driver.find_element(By.ID, "pic")
        p = Picture()

        def ready(step: int) -> None:
            wait.until(lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-step") == str(step)
                       and pic.get_attribute("data-ready") == "1")

        def click(col: float, row: float) -> None:
            ActionChains(driver).move_to_element_with_offset(pic, round(col - p.size / 2),
                                                             round(row - p.size / 2)).click().perform()

        ready(0)
        click(*p.to_pixel(*log.cube_pose[0, :2]))
        ready(5)
        click(3, 3)  # an empty corner
        ready(10)
        driver.find_element(By.TAG_NAME, "body").send_keys("s")
        ready(15)
        progress = driver.find_element(By.ID, "progress").text
        assert "3 / 48 answered (2 clicked · 1 skipped · 0 undone)" in progress, progress
        assert "skipped question 3" in driver.find_element(By.ID, "saved").text
        assert driver.find_element(By.ID, "question").text.startswith("question 4 of 48")
        ActionChains(driver).move_to_element_with_offset(pic, 0, 0).perform()
        assert driver.find_element(By.ID, "footprint").value_of_css_property("display") == "block"
        driver.save_screenshot(str(tmp_path / "page.png"))
        driver.find_element(By.TAG_NAME, "body").send_keys("u")
        ready(10)
        assert "undid question 3 (log step 10)" in driver.find_element(By.ID, "saved").text
        driver.find_element(By.TAG_NAME, "body").send_keys("s")
        ready(15)
    finally:
        driver.quit()
        server.stop()
    answers = read_answers(log_copy)
    assert sorted(answers) == [0, 5, 10] and answers[10].abstained
    a = answers[0]
    assert np.hypot(a.x_m - log.cube_pose[0, 0], a.y_m - log.cube_pose[0, 1]) < 0.005
    assert answers[5].seconds > 0
    out = tmp_path / "runs" / "tiny-human"
    assert runner.invoke(app, ["relabel", "--log", str(log_copy), "--out", str(out)]).exit_code == 0
    back = load_replay_log(out)
    assert not back.oracle.success[5] and back.abstained[10]
    assert check_paths([log_copy, out]).sound
