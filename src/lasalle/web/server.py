"""Run the app on a local port in a background thread (notebooks, browser and load tests)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def serve_in_thread(app: Any, host: str = "127.0.0.1", *, timeout: float = 30.0) -> Iterator[str]:
    """Serve ``app`` with uvicorn on a free port of ``host`` until the block ends.

    Parameters
    ----------
    app : ASGI application
        E.g. :func:`lasalle.web.create_app`'s.
    host : str
        Interface to bind (default loopback only).
    timeout : float
        Seconds to wait for the server to listen [s].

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

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, 0))
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on"))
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
    try:
        yield f"http://{host}:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout)
        sock.close()
