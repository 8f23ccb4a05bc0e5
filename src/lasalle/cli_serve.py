"""``lasalle serve``: the tuning page and its JSON API on a local server.

::

    lasalle serve [--host 127.0.0.1] [--port 8000] [--no-open]

Registered on the root command by :func:`register` (called from :mod:`lasalle.cli`).  The
page opens in a browser when one is at hand and ``--no-open`` is not given.
"""

from __future__ import annotations

import sys
import threading
import webbrowser
from typing import Annotated, Any

import typer

#: Default port of ``lasalle serve``.
DEFAULT_PORT = 8000

#: Seconds an idle HTTP connection stays open.
KEEP_ALIVE_S = 30

#: The interpreter's thread switch interval in the server process [s] (Python's default is
#: 5 ms): the event loop waits at most this long for the GIL while a worker thread turns a
#: result into JSON, so that a busy server still answers 429 and /api/health promptly.
SWITCH_INTERVAL_S = 0.0005


def _browser_at_hand() -> bool:
    """True where :mod:`webbrowser` finds a browser to open (none on a headless server)."""
    try:
        webbrowser.get()
    except webbrowser.Error:
        return False
    return True


def _url(host: str, port: int) -> str:
    shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
    if ":" in shown and not shown.startswith("["):
        shown = f"[{shown}]"  # IPv6
    return f"http://{shown}:{port}/"


def serve(
    host: Annotated[str, typer.Option("--host", help="Interface to bind (default 127.0.0.1: this machine only).")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help=f"TCP port (default {DEFAULT_PORT}).", min=1, max=65535)] = DEFAULT_PORT,
    no_open: Annotated[bool, typer.Option("--no-open", help="Do not open the page in a browser.")] = False,
) -> None:
    """Serve the interactive tuning page and its JSON API (/api/simulate, /api/verify, /api/sweep)."""
    import uvicorn

    from .web import create_app

    url = _url(host, port)
    typer.echo(f"lasalle serve: {url} (API schema at {url}openapi.json); Ctrl+C stops")
    if not no_open and _browser_at_hand():
        # Open once the server is listening: uvicorn binds within a moment of run().
        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    previous = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        # idle connections stay open longer than clients keep them (httpx: 5 s), so that the
        # server never closes one just as a client sends a request on it
        uvicorn.run(create_app(), host=host, port=port, log_level="warning", timeout_keep_alive=KEEP_ALIVE_S)
    finally:
        sys.setswitchinterval(previous)


def register(app: Any) -> None:
    """Add the ``serve`` command to the root Typer ``app``."""
    app.command("serve")(serve)
