"""The labelling page's HTTP side: a Starlette app over a :class:`LabelSession`, served by uvicorn.

Every request carries the session's token (``?token=``, as Jupyter's), compared in constant time: no other local
user or page can read the pictures or post answers. The server binds 127.0.0.1 unless told otherwise.

    GET  /?token=T                     the page
    GET  /api/question?token=T         the next question and the progress numbers (JSON)
    GET  /api/picture/{step}.png?token=T
    POST /api/answer?token=T           {"step": s, "col": c, "row": r, "seconds": t} or {"step": s, "abstain": true,
                                       "seconds": t}
    POST /api/undo?token=T

A refused request gets its 4xx status and a JSON ``{"error": "..."}``, and changes nothing. Beyond the token
(as Jupyter does, against DNS rebinding and cross-site posts): the ``Host`` header must name the bound address or
localhost, an ``Origin``, if sent, must be the page's own, an answer must say ``Content-Type: application/json``;
a body is read up to :data:`MAX_BODY` bytes, nested at most :data:`MAX_DEPTH` deep, with integers of at most
:data:`MAX_DIGITS` digits (all before conversion); unknown routes and methods answer in JSON; every response
carries ``Content-Security-Policy``, ``X-Frame-Options: DENY``, ``Referrer-Policy: no-referrer`` and
``Cache-Control: no-store``. The page itself, asked with a stale token (a server restarted since), says to use
the new URL instead of a bare 403.
"""

from __future__ import annotations

import hmac
import json
import math
import secrets
import socket
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.datastructures import MutableHeaders
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from sparq_replay.errors import InputError
from sparq_replay.label.session import LabelSession, Refused

Endpoint = Callable[[Request], Awaitable[Response]]
PAGE = (resources.files("sparq_replay.label") / "page.html").read_text()
#: The largest body read (an answer is under 200 bytes).
MAX_BODY = 4096
#: The deepest nesting of a body's arrays and objects (an answer is a flat object).
MAX_DEPTH = 4
#: The most digits of an integer in a body or a picture's step.
MAX_DIGITS = 12
HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
                               "img-src 'self'; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; "
                               "form-action 'none'",
    "X-Frame-Options": "DENY", "Referrer-Policy": "no-referrer", "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
}
STALE = ("<!doctype html><meta charset=utf-8><title>sparq-replay label: use the new address</title>"
         "<p>This page's address is from an earlier <code>sparq-replay label</code> session (or it was mistyped). "
         "Use the address the running command printed; every answer given so far is kept.</p>")
LOOPBACK = ("127.0.0.1", "localhost", "::1", "[::1]")
#: Addresses that bind every interface: the page is served under the machine's own names too.
WILDCARD = ("0.0.0.0", "::")


def new_token() -> str:
    return secrets.token_urlsafe(24)


def _number(body: dict[str, Any], key: str) -> float:
    value = body.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise Refused(400, f"{key!r} must be a finite number, got {value!r}")
    return float(value)


def _depth(raw: bytes) -> int:
    """The deepest nesting of arrays and objects in JSON text (strings skipped)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in raw.decode("utf-8", errors="replace"):
        if in_string:
            escaped, in_string = (False, True) if escaped else (ch == "\\", ch != '"')
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_DIGITS:
        raise Refused(400, f"an integer of {len(text)} digits (at most {MAX_DIGITS})")
    return int(text)


def _no_constant(text: str) -> float:
    raise Refused(400, f"{text} is not a number JSON allows")


def _step(body: dict[str, Any]) -> int:
    value = body.get("step")
    if isinstance(value, bool) or not isinstance(value, int):
        raise Refused(400, f"'step' must be an integer, got {value!r}")
    return value


def served_names(host: str, allow: tuple[str, ...] = ()) -> frozenset[str]:
    """The names a request's ``Host`` (and ``Origin``) may give for a server bound to ``host``: the loopback names
    for a loopback address; for a wildcard address (``0.0.0.0``, ``::``) the machine's own names and addresses as
    well; for another address that address; and every name in ``allow`` (``--allow-host``) in each case."""
    names = {host, *allow}
    if host in LOOPBACK or host in WILDCARD:
        names.update(LOOPBACK)
    if host in WILDCARD:
        names.update(_own_names())
    return frozenset(names | {f"[{n}]" for n in names if ":" in n and not n.startswith("[")})


def _own_names() -> set[str]:
    """This machine's host name, its fully qualified name and the addresses they resolve to."""
    names = {socket.gethostname(), socket.getfqdn()}
    for name in list(names):
        try:
            names.update(str(info[4][0]) for info in socket.getaddrinfo(name, None))
        except OSError:  # a name that does not resolve here: the name itself still counts
            continue
    return {n for n in names if n}


@dataclass(frozen=True)
class Guard:
    """What every request must carry: a ``Host`` this server is served under, an ``Origin`` (if any) of its own
    page, and the session's token, exactly once."""

    names: frozenset[str]
    port: int
    token: str

    def check(self, request: Request) -> None:
        named = request.headers.get("host", "")
        name = named.rsplit(":", 1)[0] if named.count(":") == 1 or named.startswith("[") else named
        if name not in self.names:
            raise Refused(403, f"Host {named!r} is not a name this server is served under (--allow-host adds one)")
        origin = request.headers.get("origin")
        if origin is not None and origin not in {f"http://{n}:{self.port}" for n in self.names}:
            raise Refused(403, f"Origin {origin!r} is not this page's")
        given = request.query_params.getlist("token")
        if len(given) > 1:
            raise Refused(403, "the token is given more than once: use the URL the label command printed")
        if not hmac.compare_digest((given[0] if given else "").encode(), self.token.encode()):
            raise Refused(403, "missing or wrong token: use the URL the label command printed")


async def _body_of(request: Request) -> dict[str, Any]:
    """An answer's JSON object, refused unless it is JSON, small, shallow and of bounded integers."""
    if request.headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
        raise Refused(415, "an answer must be sent as Content-Type: application/json")
    raw = b""
    async for chunk in request.stream():
        raw += chunk
        if len(raw) > MAX_BODY:
            raise Refused(413, f"the body is over {MAX_BODY} bytes")
    if _depth(raw) > MAX_DEPTH:
        raise Refused(400, f"the body is nested deeper than {MAX_DEPTH}")
    try:
        body = json.loads(raw, parse_int=_bounded_int, parse_constant=_no_constant)
    except (ValueError, RecursionError):  # JSONDecodeError, bad UTF-8, an int Python will not convert
        raise Refused(400, "the body is not JSON") from None
    if not isinstance(body, dict):
        raise Refused(400, "the body must be a JSON object")
    return body


def ascii_step(text: str) -> int:
    """A step number from a URL: ASCII digits only (``str.isdigit`` also takes '²', '٢' and '２')."""
    if not (text.isascii() and text.isdigit()) or len(text) > MAX_DIGITS:
        raise Refused(400, f"the picture's step must be an integer of at most {MAX_DIGITS} ASCII digits")
    return int(text)


@dataclass(frozen=True)
class Routes:
    """The page's routes over one session, each behind the guard; a refusal is its 4xx in JSON."""

    session: LabelSession
    guard: Guard

    def guarded(self, handler: Endpoint) -> Endpoint:
        async def wrapped(request: Request) -> Response:
            try:
                self.guard.check(request)
                return await handler(request)
            except Refused as err:
                if handler == self.page and err.status == 403 and "token" in str(err):
                    return HTMLResponse(STALE, status_code=403)
                return JSONResponse({"error": str(err)}, status_code=err.status)
        return wrapped

    async def page(self, request: Request) -> Response:
        return HTMLResponse(PAGE.replace("{{LOG}}", self.session.log.run.manifest.run_id))

    async def question(self, request: Request) -> Response:
        return JSONResponse(_finite(self.session.question()))

    async def picture(self, request: Request) -> Response:
        png = self.session.png(ascii_step(request.path_params["step"]))
        return Response(png, media_type="image/png", headers={"Cache-Control": "no-store"})

    async def answer(self, request: Request) -> Response:
        body = await _body_of(request)
        step, seconds = _step(body), _number(body, "seconds")
        if body.get("abstain") is True:
            return JSONResponse(self.session.abstain(step, seconds))
        return JSONResponse(self.session.answer(step, _number(body, "col"), _number(body, "row"), seconds))

    async def undo(self, request: Request) -> Response:
        return JSONResponse(self.session.undo())

    def table(self) -> list[Route]:
        return [Route("/", self.guarded(self.page)), Route("/api/question", self.guarded(self.question)),
                Route("/api/picture/{step}.png", self.guarded(self.picture)),
                Route("/api/answer", self.guarded(self.answer), methods=["POST"]),
                Route("/api/undo", self.guarded(self.undo), methods=["POST"])]


async def _not_found(request: Request, exc: Exception) -> Response:
    status = getattr(exc, "status_code", 404)
    words = {404: "no such route", 405: "method not allowed here"}.get(status, "refused")
    return JSONResponse({"error": f"{words}: {request.method} {request.url.path}"}, status_code=status)


async def _server_error(request: Request, exc: Exception) -> Response:
    """A bug's 500, in JSON and with the security headers (Starlette answers it outside the middleware)."""
    return JSONResponse({"error": "internal error (a bug in sparq-replay): the server's log has the traceback"},
                        status_code=500, headers=HEADERS)


def build_app(session: LabelSession, token: str, host: str = "127.0.0.1", port: int = 0,
              allow: tuple[str, ...] = ()) -> Starlette:
    """The app; every route checks the Host, the Origin and the token first, then hands the request to the
    session. ``host`` and ``port`` are what the server is bound to; ``allow`` adds names it is served under."""
    routes = Routes(session, Guard(served_names(host, allow), port, token))
    app = Starlette(routes=routes.table(), middleware=[Middleware(SecurityHeaders)],
                    exception_handlers={404: _not_found, 405: _not_found, 500: _server_error})
    app.router.redirect_slashes = False
    return app


class SecurityHeaders:
    """ASGI middleware: :data:`HEADERS` on every response, refusals and errors included."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def with_headers(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                MutableHeaders(scope=message).update(HEADERS)
            await send(message)

        await self.app(scope, receive, with_headers)


def _finite(body: dict[str, Any]) -> dict[str, Any]:
    """NaN as null (JSON has no NaN)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in body.items()}


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on (host, port); port 0 takes a free one."""
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(64)
    return sock


def serve(session: LabelSession, token: str, sock: socket.socket, host: str = "127.0.0.1",
          allow: tuple[str, ...] = ()) -> None:
    """Serve until interrupted (Ctrl-C or SIGTERM); every acknowledged answer is on disk already."""
    import uvicorn

    app = build_app(session, token, host, sock.getsockname()[1], allow)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False,
                                           h11_max_incomplete_event_size=MAX_BODY * 4))
    server.run(sockets=[sock])


def page_url(host: str, port: int, token: str, allow: tuple[str, ...] = ()) -> str:
    """The URL to print: the bound address, or for a wildcard one the first ``allow`` name or this machine's name
    (``0.0.0.0`` is not an address another machine can open)."""
    shown = (allow[0] if allow else socket.gethostname()) if host in WILDCARD else host
    return f"http://{f'[{shown}]' if ':' in shown else shown}:{port}/?token={token}"


def label_run(run_dir: Path, host: str, port: int, announce: Callable[[str, dict[str, Any]], None],
              allow: tuple[str, ...] = (), **session: Any) -> None:
    """``sparq-replay label``: hold the run's lock, open its session, bind, ``announce`` the page's URL and the
    first question, and serve until interrupted; the session and the lock are released however it ends.
    ``allow``: more names the page is served under (``--allow-host``)."""
    from sparq_replay.log.lock import locked, run_lock

    run_dir = Path(run_dir)
    with locked(run_lock(run_dir.parent, run_dir.name), f"run {run_dir.name}"):
        labelling = LabelSession(run_dir, **session)
        try:
            try:
                sock = bind(host, port)
            except OSError as err:
                raise InputError(f"cannot bind {host}:{port}: {err.strerror or err}") from None
            token = new_token()
            announce(page_url(host, sock.getsockname()[1], token, allow), labelling.question())
            serve(labelling, token, sock, host, allow)
        finally:
            labelling.close()
