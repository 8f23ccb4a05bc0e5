"""The server's guards against hostile or broken requests, as plain ASGI middleware.

* :class:`BodyLimit`: counts a request body's bytes as they arrive (``Content-Length`` or
  ``Transfer-Encoding: chunked`` alike) and answers 413 at the limit, without reading the rest;
* :class:`InternalErrors`: an unexpected exception becomes a JSON 500 in the API's error shape,
  logged with its traceback, and the connection stays open for the next request;
* :class:`HostGuard`: only requests whose ``Host`` header names this server are served (a page
  of another site cannot reach it by DNS rebinding); others get 400;
* :class:`RepeatFilter`: a :class:`logging.Filter` that lets the same message through at most
  ``per_second`` times a second and reports how many it held back.

Every refusal has the body of :class:`lasalle.web.models.ErrorResponse`:
``{"error": "<one line>", "field": null, "detail": null}``.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from starlette.exceptions import HTTPException

from ..errors import ParameterError

log = logging.getLogger("lasalle.web")

Scope = dict[str, Any]
Message = dict[str, Any]
Receive = Callable[[], Any]
Send = Callable[[Message], Any]

#: The names a server bound to loopback answers to, whatever ``--host`` says.
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


def error_body(message: str) -> bytes:
    """The API's error document for ``message`` (no field), as JSON bytes."""
    return json.dumps({"error": message, "field": None, "detail": None}).encode()


async def send_error(send: Send, status: int, message: str, headers: Iterable[tuple[bytes, bytes]] = ()) -> None:
    """Answer ``status`` with the API's error document."""
    body = error_body(message)
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *headers]})
    await send({"type": "http.response.body", "body": body, "more_body": False})


# ---------------------------------------------------------------------------------------------
# Body size
# ---------------------------------------------------------------------------------------------
class BodyTooLarge(HTTPException):
    """A request body went past the server's limit: HTTP 413.

    An :class:`~starlette.exceptions.HTTPException`, so that FastAPI passes it on from its body
    reader and the app's handler answers it in the API's error shape.
    """

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"the request body has more than {limit} bytes; the server takes at most {limit}")


class BodyLimit:
    """Answer 413 once a request body passes ``max_body_bytes``, as it streams.

    The bytes are counted in the ASGI ``receive`` channel, so a chunked body (no
    ``Content-Length``), or one longer than it claims, is cut off at the limit: at most the limit
    plus one network read is ever held.  The rest of the body is never read into memory (the
    server discards it, and drops the connection once the request's time is up).

    Parameters
    ----------
    app : ASGI application
    max_body_bytes : int
        Largest body accepted [bytes].
    """

    def __init__(self, app: Any, max_body_bytes: int) -> None:
        self.app = app
        self.max_body_bytes = int(max_body_bytes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.max_body_bytes
        for name, value in scope.get("headers", ()):
            if name == b"content-length" and value.strip().isdigit() and int(value) > limit:
                await send_error(send, 413, f"the request body has {int(value)} bytes; the server takes at most "
                                            f"{limit}")
                return
        seen = 0
        started = False

        async def counted() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise BodyTooLarge(limit)
            return message

        async def watched(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted, watched)
        except BodyTooLarge as e:  # raised outside the app's own handlers
            if started:
                raise
            await send_error(send, 413, str(e.detail))


# ---------------------------------------------------------------------------------------------
# Unexpected errors
# ---------------------------------------------------------------------------------------------
def one_line(exc: BaseException) -> str:
    """``Type: first line of the message`` (at most 200 characters); an exception group by its
    first exception."""
    while isinstance(exc, BaseExceptionGroup) and exc.exceptions:
        exc = exc.exceptions[0]
    text = str(exc).strip().splitlines()
    line = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
    return line if len(line) <= 200 else line[:197] + "..."


class InternalErrors:
    """An exception that no handler took becomes a JSON 500, ``"internal error: <one line>"``.

    It is logged on ``lasalle.web`` with its traceback.  The response is a complete one, so the
    server keeps the connection open for the client's next request (Starlette's own last resort
    answers plain text and re-raises, which makes uvicorn close the connection).  An exception
    after the response has started cannot be answered: it is logged and the connection closed.
    """

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def watched(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, watched)
        except Exception as exc:  # noqa: BLE001 - the last resort: every error gets an answer
            log.error("internal error on %s %s", scope.get("method"), scope.get("path"), exc_info=exc)
            if not started:
                await send_error(send, 500, f"internal error: {one_line(exc)}")


# ---------------------------------------------------------------------------------------------
# Host header
# ---------------------------------------------------------------------------------------------
def host_name(value: str) -> str:
    """The host of a ``Host`` header or a bind address, normalised: lower case, no port, no
    trailing dot, an IPv6 address in brackets (``[::1]``).  Empty if there is none."""
    v = value.strip().lower()
    if v.startswith("["):
        end = v.find("]")
        return v[: end + 1] if end > 0 else ""
    if v.count(":") > 1:  # a bare IPv6 address (a bind address; a Host header brackets it)
        return f"[{v}]"
    name, _, port = v.partition(":")
    if port and not port.isdigit():
        return ""
    return name.rstrip(".")


def allowed_hosts(host: str | None = None, extra: Iterable[str] = ()) -> frozenset[str]:
    """The ``Host`` names a server bound to ``host`` answers to.

    Parameters
    ----------
    host : str, optional
        The address given to ``--host`` (added unless it is a wildcard such as ``0.0.0.0``).
    extra : iterable of str
        The names of ``--allow-host``; ``*`` accepts any name (no DNS-rebinding protection).

    Returns
    -------
    frozenset of str
        :data:`LOOPBACK_NAMES`, ``host`` and ``extra``, normalised by :func:`host_name`.

    Raises
    ------
    ParameterError
        If a name of ``extra`` is empty or not a host name (it has a path, spaces, a bad port).
    """
    names = {host_name(n) for n in LOOPBACK_NAMES}
    if host and host_name(host) not in ("", "0.0.0.0", "[::]"):
        names.add(host_name(host))
    for n in extra:
        if n.strip() == "*":
            names.add("*")
            continue
        name = host_name(n)
        if not name or any(c in name for c in "/ \t@?#"):
            raise ParameterError(f"--allow-host takes a host name such as example.org or 192.168.1.20; got {n!r}")
        names.add(name)
    return frozenset(names)


@dataclass(frozen=True)
class HostGuard:
    """Serve only requests whose ``Host`` header is one of ``hosts``; answer 400 otherwise.

    A browser sends the name it resolved in ``Host``; a page of another site that rebinds its
    own name to 127.0.0.1 therefore sends its name, not this server's, and is refused.

    Parameters
    ----------
    app : ASGI application
    hosts : frozenset of str
        Accepted names (see :func:`allowed_hosts`); ``*`` accepts every name.
    """

    app: Any
    hosts: frozenset[str]

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket") or "*" in self.hosts:
            await self.app(scope, receive, send)
            return
        raw = next((v for k, v in scope.get("headers", ()) if k == b"host"), None)
        text = raw.decode("latin-1") if raw is not None else ""
        if host_name(text) in self.hosts:
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008})
            return
        listed = ", ".join(sorted(self.hosts))
        if raw is None:
            message = f"a request must name the server in a Host header ({listed})"
        else:
            name = host_name(text)
            fix = f"; to serve it, start the server with --allow-host {name}" if name else ""
            message = f"the Host header {text!r} is not a name of this server ({listed}){fix}"
        await send_error(send, 400, message)


# ---------------------------------------------------------------------------------------------
# Logging
# ---------------------------------------------------------------------------------------------
@dataclass
class _Window:
    start: float
    passed: int = 0
    held: int = 0


class RepeatFilter(logging.Filter):
    """Let one message through at most ``per_second`` times a second.

    Messages are the same when they come from the same logger at the same level with the same
    first line of their format string (so ``"%s: connection lost"`` from a thousand clients is
    one message).  The first record let through after a second with held-back ones says how
    many were held back: ``"... [412 more like this in the last 1.0 s]"``.

    Parameters
    ----------
    per_second : int
        Records of one message let through per second, >= 1.
    clock : callable
        Seconds, monotonic (tests pass a fake).

    Raises
    ------
    ParameterError
        If ``per_second < 1``.
    """

    def __init__(self, per_second: int = 5, *, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        if isinstance(per_second, bool) or not isinstance(per_second, int) or per_second < 1:
            raise ParameterError(f"per_second must be an integer >= 1; got {per_second!r}")
        self.per_second = per_second
        self._clock = clock
        self._windows: dict[tuple[str, int, str], _Window] = {}
        self._lock = threading.Lock()

    def filter(self, record: logging.LogRecord) -> bool:
        template = str(record.msg).split("\n", 1)[0]
        key = (record.name, record.levelno, template)
        now = self._clock()
        with self._lock:
            w = self._windows.get(key)
            if w is None or now - w.start >= 1.0:
                held, span = (w.held, now - w.start) if w is not None else (0, 0.0)
                if len(self._windows) > 1000:  # forget messages not seen for a minute
                    self._windows = {k: v for k, v in self._windows.items() if now - v.start < 60.0}
                self._windows[key] = _Window(start=now, passed=1)
                if held:
                    try:
                        text = record.getMessage()
                    except Exception:  # noqa: BLE001 - a bad format is the logger's to report
                        text = str(record.msg)
                    record.msg, record.args = f"{text} [{held} more like this in the last {span:.1f} s]", None
                return True
            if w.passed < self.per_second:
                w.passed += 1
                return True
            w.held += 1
            return False


#: The loggers a server's floods come from: uvicorn's, asyncio's (accept errors), lasalle.web.
FLOOD_LOGGERS = ("uvicorn", "uvicorn.error", "uvicorn.access", "asyncio", "lasalle.web")


def limit_repeated_logs(per_second: int = 5, loggers: Iterable[str] = FLOOD_LOGGERS) -> RepeatFilter:
    """Install one :class:`RepeatFilter` on each of ``loggers`` (once: a logger that has one
    keeps it); return the filter installed."""
    f = RepeatFilter(per_second)
    for name in loggers:
        logger = logging.getLogger(name)
        if not any(isinstance(x, RepeatFilter) for x in logger.filters):
            logger.addFilter(f)
    return f
