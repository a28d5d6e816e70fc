"""The labelling page's edges a new user met (issue 44): a step is ASCII digits only, no input reaches a 5xx (a
property test over the routes' path and body with unicode text), a bug's 500 still carries the security headers,
a duplicated token is refused, and ``--host 0.0.0.0`` answers under the machine's names and ``--allow-host``'s.
The server is the real app under a real uvicorn, in a thread of the test, on real sockets."""

from __future__ import annotations

import http.client
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sparq_replay.label.server import WILDCARD, bind, build_app, served_names
from sparq_replay.label.session import LabelSession

TOKEN = "t0ken-of-the-test"


@pytest.fixture
def log_copy(tiny_no_oracle_run: Path, tmp_path: Path) -> Path:
    """The session's tiny no_oracle log, copied: labelling writes into the run."""
    target = tmp_path / "runs" / tiny_no_oracle_run.name
    shutil.copytree(tiny_no_oracle_run, target)
    return target


@contextmanager
def live(session: LabelSession, host: str = "127.0.0.1", allow: tuple[str, ...] = ()) -> Iterator[int]:
    """The page served by uvicorn in a thread on ``host``; yields the port, stops the server on exit."""
    import uvicorn

    sock = bind(host, 0)
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(build_app(session, TOKEN, host, port, allow), log_level="critical",
                                           access_log=False))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.01)
    try:
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=30)
        sock.close()


def request(port: int, method: str, path: str, body: bytes = b"", headers: dict[str, str] | None = None,
            address: str = "127.0.0.1", query: str = f"token={TOKEN}") -> tuple[int, dict[str, str], bytes]:
    """Exactly these headers (the Host the test names): status, headers (lower-case), body."""
    conn = http.client.HTTPConnection(address, port, timeout=30)
    try:
        conn.putrequest(method, f"{path}?{query}", skip_host=True, skip_accept_encoding=True)
        for k, v in {"Host": f"{address}:{port}", "Content-Length": str(len(body)), **(headers or {})}.items():
            conn.putheader(k, v)
        conn.endheaders()
        conn.send(body)
        r = conn.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    finally:
        conn.close()


def test_a_pictures_step_is_ascii_digits_only(log_copy):
    """'²' and '₂' answered 500 (``isdigit`` takes them, ``int`` does not); '٢' and '２' were taken as step 2."""
    with LabelSession(log_copy) as session, live(session) as port:
        assert request(port, "GET", "/api/picture/2.png")[0] == 200
        for text in ("²", "₂", "٢", "２", "𝟐", "1_0", " 2", "+2", "-2"):
            status, headers, body = request(port, "GET", f"/api/picture/{urllib.parse.quote(text)}.png")
            assert status == 400 and json.loads(body)["error"], (text, status, body[:200])
            assert headers.get("x-frame-options") == "DENY"


def test_a_duplicated_token_is_refused(log_copy):
    with LabelSession(log_copy) as session, live(session) as port:
        assert request(port, "GET", "/api/question")[0] == 200
        for query in (f"token=wrong&token={TOKEN}", f"token={TOKEN}&token={TOKEN}", f"token={TOKEN}&token=wrong"):
            status, _, body = request(port, "GET", "/api/question", query=query)
            assert status == 403 and b"more than once" in body, (query, status, body)


def test_a_bugs_500_is_json_with_the_security_headers(log_copy):
    """Starlette answers an unhandled exception outside the app's middleware; the 500 must still carry the
    headers. The session's ``png`` is replaced by one that raises: a stand-in for a bug, since no input reaches
    a 5xx any more (the property test below)."""
    with LabelSession(log_copy) as session, live(session) as port:
        def broken(step: int) -> bytes:
            raise RuntimeError("a bug")

        session.png = broken  # type: ignore[method-assign]
        status, headers, body = request(port, "GET", "/api/picture/0.png")
        assert status == 500 and "bug" in json.loads(body)["error"]
        assert headers.get("x-frame-options") == "DENY" and "frame-ancestors 'none'" in headers[
            "content-security-policy"]


VALUES = st.one_of(st.none(), st.booleans(), st.integers(min_value=-10**15, max_value=10**15),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20),
                   st.lists(st.integers(min_value=-5, max_value=500), max_size=3))
BODIES = st.one_of(
    st.dictionaries(st.one_of(st.sampled_from(["step", "col", "row", "seconds", "abstain"]), st.text(max_size=8)),
                    VALUES, max_size=6).map(lambda d: json.dumps(d, allow_nan=True).encode()),
    st.text(max_size=60).map(str.encode), st.binary(max_size=60))


def test_no_input_reaches_a_5xx(log_copy):
    """Unicode text in the picture's step, arbitrary JSON objects, text and bytes as an answer's body: every
    response is under 500 and carries the security headers."""
    with LabelSession(log_copy) as session, live(session) as port:
        @settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck), database=None)
        @given(st.text(min_size=1, max_size=16))
        def pictures(text: str) -> None:
            status, headers, _ = request(port, "GET", f"/api/picture/{urllib.parse.quote(text, safe='')}.png")
            assert status < 500 and headers.get("x-frame-options") == "DENY", (text, status)

        @settings(max_examples=200, deadline=None, suppress_health_check=list(HealthCheck), database=None)
        @given(BODIES, st.sampled_from(["/api/answer", "/api/undo"]))
        def answers(body: bytes, path: str) -> None:
            status, headers, text = request(port, "POST", path, body, {"Content-Type": "application/json"})
            assert status < 500 and headers.get("x-frame-options") == "DENY", (body, status, text[:200])

        pictures()
        answers()


def test_the_names_a_page_is_served_under():
    assert served_names("127.0.0.1") >= {"127.0.0.1", "localhost", "::1", "[::1]"}
    assert served_names("10.1.2.3") == {"10.1.2.3"}
    assert served_names("10.1.2.3", ("lab.example",)) == {"10.1.2.3", "lab.example"}
    assert socket.gethostname() in served_names("0.0.0.0") and "localhost" in served_names("::")
    assert set(WILDCARD) <= served_names("0.0.0.0") | served_names("::")


def _second_loopback_works() -> bool:
    try:
        with socket.create_connection(("127.0.0.2", 9), timeout=1):
            return True
    except ConnectionRefusedError:
        return True  # the address answers (nothing listens on port 9)
    except OSError:
        return False


@pytest.mark.skipif(not _second_loopback_works(), reason="127.0.0.2 is not routed to loopback here")
def test_host_0000_is_reachable_under_the_machines_names_and_allow_host(log_copy):
    """Bound to 0.0.0.0, the page refused every Host but '0.0.0.0:PORT', so no other machine could open it.
    Now it answers under this machine's name and under ``--allow-host`` (127.0.0.2 standing in for a LAN
    address), and still refuses a name it is not served under."""
    with LabelSession(log_copy) as session, live(session, "0.0.0.0", ("127.0.0.2",)) as port:
        assert request(port, "GET", "/api/question", address="127.0.0.2")[0] == 200
        own = {"Host": f"{socket.gethostname()}:{port}"}
        assert request(port, "GET", "/api/question", headers=own, address="127.0.0.2")[0] == 200
        status, _, body = request(port, "GET", "/api/question", headers={"Host": f"evil.example:{port}"},
                                  address="127.0.0.2")
        assert status == 403 and b"--allow-host" in body
    with LabelSession(log_copy) as session, live(session, "0.0.0.0") as port:
        assert request(port, "GET", "/api/question", address="127.0.0.2")[0] == 403  # not allowed: refused


def test_label_prints_a_url_another_machine_can_open(log_copy):
    """``label --host 0.0.0.0 --allow-host 127.0.0.2`` prints the URL under the allowed name, and it opens."""
    exe = Path(sys.executable).with_name("sparq-replay")
    proc = subprocess.Popen([str(exe), "label", "--log", str(log_copy), "--port", "0", "--host", "0.0.0.0",
                             "--allow-host", "127.0.0.2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "COLUMNS": "300"})
    try:
        line = proc.stdout.readline()
        match = re.search(r"http://127\.0\.0\.2:(\d+)/\?token=(\S+)", line)
        assert match, line + proc.stderr.read()
        conn = http.client.HTTPConnection("127.0.0.2", int(match[1]), timeout=30)
        conn.request("GET", f"/api/question?token={match[2]}")
        assert conn.getresponse().status == 200
        conn.close()
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        proc.stdout.close()
        proc.stderr.close()
