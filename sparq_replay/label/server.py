"""The labelling page's HTTP side: a Starlette app over a :class:`LabelSession`, served by uvicorn.

Every request carries the session's token (``?token=``, as Jupyter's), compared in constant time: no other local
user or page can read the pictures or post answers. The server binds 127.0.0.1 unless told otherwise.

    GET  /?token=T                     the page
    GET  /api/question?token=T         the next question and the progress numbers (JSON)
    GET  /api/picture/{step}.png?token=T
    POST /api/answer?token=T           {"step": s, "col": c, "row": r, "seconds": t} or {"step": s, "abstain": true,
                                       "seconds": t}
    POST /api/undo?token=T

A refused request gets its 4xx status and a JSON ``{"error": "..."}``, and changes nothing.
"""

from __future__ import annotations

import hmac
import json
import math
import secrets
import socket
from collections.abc import Awaitable, Callable
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from sparq_replay.label.session import LabelSession, Refused

Endpoint = Callable[[Request], Awaitable[Response]]
PAGE = (resources.files("sparq_replay.label") / "page.html").read_text()


def new_token() -> str:
    return secrets.token_urlsafe(24)


def _number(body: dict[str, Any], key: str) -> float:
    value = body.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise Refused(400, f"{key!r} must be a finite number, got {value!r}")
    return float(value)


def _step(body: dict[str, Any]) -> int:
    value = body.get("step")
    if isinstance(value, bool) or not isinstance(value, int):
        raise Refused(400, f"'step' must be an integer, got {value!r}")
    return value


def build_app(session: LabelSession, token: str) -> Starlette:
    """The app; every route checks the token first, then hands the request to the session."""

    def guard(request: Request) -> None:
        given = request.query_params.get("token", "")
        if not hmac.compare_digest(given.encode(), token.encode()):
            raise Refused(403, "missing or wrong token: use the URL the label command printed")

    async def body_of(request: Request) -> dict[str, Any]:
        try:
            body = json.loads(await request.body())
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise Refused(400, "the body is not JSON") from None
        if not isinstance(body, dict):
            raise Refused(400, "the body must be a JSON object")
        return body

    def refusals(handler: Endpoint) -> Endpoint:
        async def wrapped(request: Request) -> Response:
            try:
                guard(request)
                return await handler(request)
            except Refused as err:
                return JSONResponse({"error": str(err)}, status_code=err.status)
        return wrapped

    @refusals
    async def page(request: Request) -> Response:
        return HTMLResponse(PAGE.replace("{{LOG}}", session.log.run.manifest.run_id))

    @refusals
    async def question(request: Request) -> Response:
        return JSONResponse(_finite(session.question()))

    @refusals
    async def picture(request: Request) -> Response:
        try:
            step = int(request.path_params["step"])
        except ValueError:
            raise Refused(400, "the picture's step must be an integer") from None
        return Response(session.png(step), media_type="image/png", headers={"Cache-Control": "no-store"})

    @refusals
    async def answer(request: Request) -> Response:
        body = await body_of(request)
        step, seconds = _step(body), _number(body, "seconds")
        if body.get("abstain") is True:
            return JSONResponse(session.abstain(step, seconds))
        return JSONResponse(session.answer(step, _number(body, "col"), _number(body, "row"), seconds))

    @refusals
    async def undo(request: Request) -> Response:
        return JSONResponse(session.undo())

    return Starlette(routes=[
        Route("/", page), Route("/api/question", question), Route("/api/picture/{step}.png", picture),
        Route("/api/answer", answer, methods=["POST"]), Route("/api/undo", undo, methods=["POST"]),
    ])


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


def serve(session: LabelSession, token: str, sock: socket.socket) -> None:
    """Serve until interrupted (Ctrl-C or SIGTERM); every acknowledged answer is on disk already."""
    import uvicorn

    server = uvicorn.Server(uvicorn.Config(build_app(session, token), log_level="warning", access_log=False))
    server.run(sockets=[sock])


def label_run(run_dir: Path, host: str, port: int, announce: Callable[[str, dict[str, Any]], None],
              **session: Any) -> None:
    """``sparq-replay label``: hold the run's lock, open its session, bind, ``announce`` the page's URL and the
    first question, and serve until interrupted; the session and the lock are released however it ends."""
    from sparq_replay.log.lock import locked, run_lock

    run_dir = Path(run_dir)
    with locked(run_lock(run_dir.parent, run_dir.name), f"run {run_dir.name}"):
        labelling = LabelSession(run_dir, **session)
        try:
            try:
                sock = bind(host, port)
            except OSError as err:
                raise ValueError(f"cannot bind {host}:{port}: {err.strerror or err}") from None
            token = new_token()
            shown = f"[{host}]" if ":" in host else host
            announce(f"http://{shown}:{sock.getsockname()[1]}/?token={token}", labelling.question())
            serve(labelling, token, sock)
        finally:
            labelling.close()
