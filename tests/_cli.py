"""Invoke the ``lasalle`` CLI in-process for the CLI tests (stdout and stderr kept apart)."""

from __future__ import annotations

from typer.testing import CliRunner

from lasalle.cli import app


def _runner() -> CliRunner:
    try:  # Click < 8.2 mixes stderr into stdout unless told not to
        return CliRunner(mix_stderr=False)  # type: ignore[call-arg]
    except TypeError:
        return CliRunner()


def run(*args: str):
    """``lasalle ARGS...`` -> click's Result."""
    return _runner().invoke(app, [str(a) for a in args])
