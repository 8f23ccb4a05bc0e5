"""The uvicorn server of ``lasalle serve``, hardened; and a server in a background thread
(notebooks, browser and load tests).

What the server adds to uvicorn's defaults (see ``docs/hardening.md``):

* **request timeout**: a request's head and body must arrive within
  :attr:`ServerSettings.request_timeout_s` of its first byte (of the connection, for the first
  request); a client that trickles its headers (slowloris) or its body is answered 408 (or, in
  its body, simply cut off) and disconnected.  An idle connection between requests is closed
  after :attr:`ServerSettings.keep_alive_s`;
* **connection cap**: at most :func:`connection_cap` connections at once, below the process's
  file limit (``RLIMIT_NOFILE``), with a listen backlog that keeps a burst of accepts below it
  too; a connection past the cap closes the oldest one that is waiting on its client (idle or
  still sending its request), so that a flood of slow clients cannot lock out a new one; when
  every connection has a request in progress, the new one is answered 503;
* **Host check** (:class:`~lasalle.web.guard.HostGuard`): 400 unless ``Host`` names this server;
* **repeated log lines** are rate-limited (:class:`~lasalle.web.guard.RepeatFilter`).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError
from .guard import HostGuard, allowed_hosts, error_body, limit_repeated_logs

#: Most connections at once, whatever the file limit allows.
MAX_CONNECTIONS = 4096


def _raw_response(status: int, reason: str, message: str) -> bytes:
    body = error_body(message)
    return (f"HTTP/1.1 {status} {reason}\r\ncontent-type: application/json\r\ncontent-length: {len(body)}\r\n"
            "connection: close\r\n\r\n").encode() + body


def _file_limit() -> int | None:
    """The soft ``RLIMIT_NOFILE`` of this process (None where there is none to read)."""
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return None
    soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    return None if soft == resource.RLIM_INFINITY else int(soft)


#: File descriptors of the process's own: modules, pipes, the kernels' caches, the listening
#: socket, the worker threads' files.
OWN_FILES = 64


def _reserve(files: int) -> int:
    """File descriptors kept for everything but live connections: :data:`OWN_FILES`, and the
    connections being accepted or closed (up to a listen backlog each, with room to spare)."""
    return max(2 * OWN_FILES, files // 4)


def connection_cap(files: int | None = None) -> int:
    """Most connections at once for a process allowed ``files`` open files (default: this
    process's soft ``RLIMIT_NOFILE``): the limit less a quarter (at least 64) kept for
    everything else (at least 128), at most :data:`MAX_CONNECTIONS`, at least 8."""
    files = _file_limit() if files is None else int(files)
    if files is None:
        return 1000  # pragma: no cover - Windows: no per-process descriptor limit to respect
    return max(8, min(MAX_CONNECTIONS, files - _reserve(files)))


def listen_backlog(files: int | None = None) -> int:
    """The listen backlog: asyncio accepts up to this many connections at a time before the
    connections it then closes free their descriptors, so cap + 2 x backlog stays below the
    file limit."""
    files = _file_limit() if files is None else int(files)
    if files is None:
        return 2048  # pragma: no cover - Windows
    return max(8, min(2048, (_reserve(files) - OWN_FILES) // 4))


@dataclass(frozen=True, kw_only=True)
class ServerSettings:
    """How the server treats slow, idle and numerous clients.

    Attributes
    ----------
    request_timeout_s : float
        A request's head and body must arrive within this time of its first byte [s].
    keep_alive_s : float
        An idle connection between requests is closed after this time [s] (longer than clients
        keep theirs: httpx 5 s, so that the server never closes one as a request is sent on it).
    max_connections : int or None
        Most connections at once; None: :func:`connection_cap` of the file limit.
    max_head_bytes : int
        Largest request head (request line and headers) [bytes]; a larger one gets 400.
    log_repeats_per_s : int
        One log message is written at most this many times a second (the rest are counted).

    Raises
    ------
    ParameterError
        If a value is not positive.
    """

    request_timeout_s: float = 10.0
    keep_alive_s: float = 30.0
    max_connections: int | None = None
    max_head_bytes: int = 16 * 1024
    log_repeats_per_s: int = 5

    def __post_init__(self) -> None:
        for name in ("request_timeout_s", "keep_alive_s", "max_head_bytes", "log_repeats_per_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ParameterError(f"ServerSettings.{name} must be a positive number; got {v!r}")
        m = self.max_connections
        if m is not None and (isinstance(m, bool) or not isinstance(m, int) or m < 1):
            raise ParameterError(f"ServerSettings.max_connections must be an integer >= 1 or None; got {m!r}")

    def uvicorn_options(self) -> dict[str, Any]:
        """Keyword arguments of :class:`uvicorn.Config` / :func:`uvicorn.run` for these settings
        (the protocol class enforces the timeout and the cap)."""
        cap = connection_cap() if self.max_connections is None else self.max_connections
        return {
            "http": guarded_protocol(request_timeout_s=self.request_timeout_s, max_connections=cap),
            "backlog": listen_backlog(),
            "timeout_keep_alive": self.keep_alive_s,
            "h11_max_incomplete_event_size": self.max_head_bytes,
            "log_level": "warning",
        }


def guarded_protocol(*, request_timeout_s: float, max_connections: int) -> type:
    """uvicorn's h11 protocol with a request timeout and a connection cap (one class per server:
    it holds that server's queue of connections waiting on their clients).

    Parameters
    ----------
    request_timeout_s : float
        See :attr:`ServerSettings.request_timeout_s` [s].
    max_connections : int
        Most connections at once.
    """
    import h11
    from uvicorn.protocols.http.h11_impl import H11Protocol

    timed_out = _raw_response(408, "Request Timeout", f"the request did not arrive within {request_timeout_s:g} s")
    busy = _raw_response(503, "Service Unavailable",
                         f"the server has {max_connections} connections with requests in progress; retry in a moment")
    # connections waiting on their client (idle, or sending a request), oldest first: the ones
    # that make room for a new connection past the cap
    waiting: dict[Any, None] = {}

    class GuardedH11Protocol(H11Protocol):
        _request_timer: Any = None

        def connection_made(self, transport: Any) -> None:  # type: ignore[override]
            super().connection_made(transport)
            self._track()
            if len(self.connections) > max_connections:
                self._make_room()

        def data_received(self, data: bytes) -> None:
            super().data_received(data)
            self._track()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            self._track(after_response=True)

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            waiting.pop(self, None)
            super().connection_lost(exc)

        # -- the request timer ----------------------------------------------------------------
        def _track(self, after_response: bool = False) -> None:
            """Time the request while its head or body is still to come; not while the app
            answers, nor while idle between requests (the keep-alive timeout's business)."""
            if self.transport.is_closing():
                self._disarm()
            else:
                state = self.conn.their_state
                if state is h11.SEND_BODY or (state is h11.IDLE and not after_response):
                    if self._request_timer is None:
                        self._request_timer = self.loop.call_later(request_timeout_s, self._timed_out)
                else:
                    self._disarm()
            if not self.transport.is_closing() and (
                    self._request_timer is not None or self.timeout_keep_alive_task is not None):
                waiting.setdefault(self, None)
            else:
                waiting.pop(self, None)

        def _disarm(self) -> None:
            if self._request_timer is not None:
                self._request_timer.cancel()
                self._request_timer = None

        def _timed_out(self) -> None:
            self._request_timer = None
            waiting.pop(self, None)
            if self.transport.is_closing():
                return
            if self.conn.their_state is h11.IDLE and (self.cycle is None or self.cycle.response_complete):
                self.transport.write(timed_out)  # the head never arrived: no response is under way
            self.transport.close()

        # -- the cap ----------------------------------------------------------------------------
        def _make_room(self) -> None:
            victim = next((c for c in waiting if c is not self and not c.transport.is_closing()), None)
            if victim is None:
                waiting.pop(self, None)
                self._disarm()
                self.transport.write(busy)
                self.transport.close()
                return
            waiting.pop(victim, None)
            victim._disarm()
            victim.transport.close()

    return GuardedH11Protocol


def guarded_app(app: Any, host: str | None = "127.0.0.1", allow_hosts: Iterable[str] = ()) -> HostGuard:
    """``app`` behind the Host check of a server bound to ``host`` (see
    :func:`~lasalle.web.guard.allowed_hosts`).

    Raises
    ------
    ParameterError
        If a name of ``allow_hosts`` is not a host name.
    """
    return HostGuard(app, allowed_hosts(host, allow_hosts))


@contextlib.contextmanager
def serve_in_thread(app: Any, host: str = "127.0.0.1", *, timeout: float = 30.0, allow_hosts: Iterable[str] = (),
                    settings: ServerSettings | None = None) -> Iterator[str]:
    """Serve ``app`` with the hardened uvicorn server on a free port of ``host`` until the block
    ends.

    Parameters
    ----------
    app : ASGI application
        E.g. :func:`lasalle.web.create_app`'s.
    host : str
        Interface to bind (default loopback only).
    timeout : float
        Seconds to wait for the server to listen [s].
    allow_hosts : iterable of str
        Host names accepted besides the loopback names and ``host`` (``--allow-host``).
    settings : ServerSettings, optional
        Timeouts and caps (default :class:`ServerSettings()`).

    Yields
    ------
    str
        The base URL, ``http://HOST:PORT``.

    Raises
    ------
    RuntimeError
        If the server does not start within ``timeout`` (its thread's error is chained).
    """
    import uvicorn

    settings = ServerSettings() if settings is None else settings
    limit_repeated_logs(settings.log_repeats_per_s)
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, 0))
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(guarded_app(app, host, allow_hosts), lifespan="on",
                                           **settings.uvicorn_options()))
    failure: list[BaseException] = []

    def run() -> None:
        try:
            server.run(sockets=[sock])
        except BaseException as e:  # noqa: BLE001 - chained into the RuntimeError of the waiting thread
            failure.append(e)

    thread = threading.Thread(target=run, name="lasalle-serve", daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout
    while not server.started:
        if failure or not thread.is_alive() or time.monotonic() > deadline:
            server.should_exit = True
            sock.close()
            cause = failure[0] if failure else None
            raise RuntimeError(f"the server did not start on {host}:{port} within {timeout:g} s") from cause
        time.sleep(0.01)
    shown = f"[{host}]" if ":" in host else host
    try:
        yield f"http://{shown}:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout)
        sock.close()
