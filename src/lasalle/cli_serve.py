"""``lasalle serve``: the tuning page and its JSON API on a local server.

::

    lasalle serve [--host 127.0.0.1] [--port 8000] [--allow-host NAME ...] [--no-open]

Registered on the root command by :func:`register` (called from :mod:`lasalle.cli`).  The
page opens in a browser when one is at hand and ``--no-open`` is not given.  The server
answers only requests whose ``Host`` header names it (127.0.0.1, localhost, [::1] and
``--host``; ``--allow-host`` adds names), and times out slow clients and caps connections (see
:mod:`lasalle.web.server` and ``docs/hardening.md``).
"""

from __future__ import annotations

import sys
import threading
import webbrowser
from typing import Annotated, Any, Optional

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
    ctx: typer.Context,
    host: Annotated[str, typer.Option("--host", help="Interface to bind (default 127.0.0.1: this machine only).")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help=f"TCP port (default {DEFAULT_PORT}).", min=1, max=65535)] = DEFAULT_PORT,
    no_open: Annotated[bool, typer.Option("--no-open", help="Do not open the page in a browser.")] = False,
    allow_host: Annotated[list[str] | None, typer.Option(
        "--allow-host", metavar="NAME",
        help="Also answer requests naming this host (repeatable; the page refuses other names, against DNS "
             "rebinding; '*' accepts any).")] = None,
    systems: Annotated[
        Optional[list[str]],
        typer.Option("--systems", metavar="PATH", help="A Python file or module declaring systems to serve (repeatable)."),
    ] = None,
) -> None:
    """Serve the interactive tuning page and its JSON API (/api/simulate, /api/verify, /api/sweep)."""
    import uvicorn

    from .cli import CliError, root_systems
    from .declare.registry import RegistryError, discover
    from .errors import ParameterError
    from .web import create_app
    from .web.guard import limit_repeated_logs
    from .web.server import ServerSettings, guarded_app

    try:
        registry = discover([*root_systems(ctx), *(systems or [])])
    except RegistryError as e:
        raise CliError(str(e)) from None
    try:
        app = guarded_app(create_app(registry=registry), host, allow_host or ())
    except ParameterError as e:
        raise typer.BadParameter(str(e), param_hint="--allow-host") from None
    settings = ServerSettings(keep_alive_s=KEEP_ALIVE_S)
    limit_repeated_logs(settings.log_repeats_per_s)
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
        uvicorn.run(app, host=host, port=port, **settings.uvicorn_options())
    finally:
        sys.setswitchinterval(previous)


def register(app: Any) -> None:
    """Add the ``serve`` command to the root Typer ``app``."""
    app.command("serve")(serve)
