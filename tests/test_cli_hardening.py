"""The command line under hostile input, resource limits and Ctrl-C (issue 11, items 2 and 8-14).

Each test reproduces one failure of the issue; the oracles are the issue's own contract:

* bad input or a resource limit: exit status 2 and exactly one ``Error:`` line naming the
  option the user typed (never a traceback, never ``x0`` or ``divergence_bound``, which are
  not options); an internal error: exit status 70, one line, the traceback only with
  ``--debug``; Ctrl-C: exit status 130 within a second;
* a command that fails leaves no new output file and the previous one byte for byte;
* an estimate is refused before anything is allocated or run: the refusal must come back in
  well under a second, where running would take minutes or exhaust the memory;
* numbers are ASCII: Python's ``float`` accepts ``'１'`` (full-width one) and ``'1_0'``; the
  command line must not.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _cli import run

import lasalle as L
from lasalle import cli, cli_sweep
from lasalle.sim import Dopri5, Euler, simulate

ROOT = Path(__file__).resolve().parents[1]


def one_error_line(r, code: int = 2) -> str:
    """The single stderr line of a refused command (exit ``code``, no traceback)."""
    assert r.exit_code == code, (r.exit_code, r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("Error: "), lines[0]
    assert "Traceback" not in r.stderr + r.stdout
    return lines[0]


@pytest.fixture
def blocker(tmp_path) -> Path:
    """A plain file: any path below it cannot be created, even by root (ENOTDIR / EEXIST)."""
    f = tmp_path / "a-file"
    f.write_text("not a folder\n")
    return f


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name)


# ---------------------------------------------------------------------------------------------
# Item 2: outputs whole or not at all, committed together
# ---------------------------------------------------------------------------------------------
def test_simulate_with_an_unwritable_plot_leaves_no_new_csv_and_the_old_one_intact(tmp_path, blocker):
    old, new = tmp_path / "a.csv", tmp_path / "b.csv"
    old.write_text("the previous results\n")
    for out in (old, new):
        line = one_error_line(run("simulate", "scalar-arm", "--t-final", "1", "--out", out,
                                  "--plot", blocker / "fig" / "a.png"))
        assert "cannot write --plot" in line and "nothing was written" in line
    assert old.read_text() == "the previous results\n"
    assert not new.exists()
    assert _leftovers(tmp_path) == []


def test_verify_with_an_unwritable_plot_leaves_no_new_json_and_the_old_one_intact(tmp_path, blocker):
    old, new = tmp_path / "ok.json", tmp_path / "new.json"
    old.write_text("{}\n")
    for out in (old, new):
        r = run("verify", "two-link", "--json", out, "--plot", blocker / "region.png")
        line = one_error_line(r)
        assert "cannot write --plot" in line
    assert old.read_text() == "{}\n"
    assert not new.exists()
    assert _leftovers(tmp_path) == []


def test_out_and_plot_naming_one_file_is_refused(tmp_path):
    line = one_error_line(run("simulate", "scalar-arm", "--out", tmp_path / "x.png", "--plot", tmp_path / "x.png"))
    assert "--out and --plot name the same file" in line


# ---------------------------------------------------------------------------------------------
# Item 10: one Error line, never a traceback; a bug has its own exit status
# ---------------------------------------------------------------------------------------------
def test_overflowing_gravity_is_one_line_and_leaves_no_csv(tmp_path):
    out = tmp_path / "g.csv"
    line = one_error_line(run("simulate", "two-link", "--g", "1e308", "--out", out))
    assert "run 0 has no finite sample" in line and "--g 1e+308" in line, line
    assert not out.exists()


def test_sweep_into_an_unwritable_folder_is_one_line(blocker):
    line = one_error_line(run("sweep", "two-link", "--out", blocker / "store", "--grid", "k1=1:2:2",
                              "--t-final", "1", "--metrics", "final_error"))
    assert "cannot write the sweep store --out" in line


def test_sweep_plot_of_one_axis_twice_is_refused_before_the_sweep_runs(tmp_path):
    out = tmp_path / "s"
    t0 = time.perf_counter()
    line = one_error_line(run("sweep", "two-link", "--out", out, "--ic-grid", "q1=-1:1:40", "--ic-grid", "q2=-1:1:40",
                              "--t-final", "5", "--metrics", "final_error", "--plot", "q1,q1"))
    assert "--plot q1,q1: a heatmap needs two different axes" in line
    assert time.perf_counter() - t0 < 5 and not out.exists()  # 1600 runs were never started


def test_verify_samples_beyond_memory_are_refused_before_allocating():
    t0 = time.perf_counter()
    line = one_error_line(run("verify", "scalar-arm", "--samples", "2000000000"))
    assert time.perf_counter() - t0 < 5
    assert re.search(r"--samples 2000000000: .* needs about [0-9.]+ GB of memory; the limit is [0-9.]+ GB .*"
                     r"--max-memory", line), line


J_ITEM_9 = ["1000", "1e12", "0", "0.001", "1e300", "-1e-9", "1", "1000", "1e-300"]


@pytest.mark.parametrize("command", ["simulate", "verify"])
def test_the_inertia_of_item_9_is_refused_naming_j(tmp_path, command):
    out = ["--out", tmp_path / "x.csv"] if command == "simulate" else []
    line = one_error_line(run(command, "rigid-body", "--j", *J_ITEM_9, "--kinematics", "mrp", "--k2", "50", *out))
    assert "--j" in line and "symmetric" in line


@pytest.mark.parametrize("command", ["simulate", "verify"])
def test_an_ill_conditioned_inertia_is_refused_naming_j(tmp_path, command):
    out = ["--out", tmp_path / "x.csv"] if command == "simulate" else []
    line = one_error_line(run(command, "rigid-body", "--j", "1e-6", "0", "0", "0", "1", "0", "0", "0", "1e12", *out))
    assert line.startswith("Error: invalid --j ") and "well conditioned" in line


def _raise(exc: BaseException):
    def f(*a, **k):
        raise exc
    return f


def test_an_internal_error_exits_70_in_one_line_and_debug_shows_the_traceback(tmp_path, monkeypatch):
    monkeypatch.setattr(cli, "simulate", _raise(RuntimeError("a bug")))
    args = ["simulate", "scalar-arm", "--t-final", "1", "--out", tmp_path / "x.csv"]
    line = one_error_line(run(*args), cli.EXIT_INTERNAL)
    assert "internal error (a bug in lasalle" in line and "RuntimeError: a bug" in line and "--debug" in line
    r = run("--debug", *args)
    assert r.exit_code == cli.EXIT_INTERNAL
    assert "Traceback (most recent call last)" in r.stderr and "RuntimeError: a bug" in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("Error: internal error")
    assert cli.EXIT_INTERNAL not in (0, cli.EXIT_NOT_CERTIFIED, cli.EXIT_USAGE, cli.EXIT_RUN_FAILED)


@pytest.mark.parametrize("exc", [MemoryError(), np.linalg.LinAlgError("Singular matrix"), OSError(28, "No space left")])
def test_resource_and_numerical_failures_are_bad_input_in_one_line(tmp_path, monkeypatch, exc):
    monkeypatch.setattr(cli, "simulate", _raise(exc))
    line = one_error_line(run("simulate", "scalar-arm", "--t-final", "1", "--out", tmp_path / "x.csv"))
    assert "internal error" not in line


# ---------------------------------------------------------------------------------------------
# Item 11: estimates before running; Ctrl-C
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args, pattern", [
    (["simulate", "two-link", "--solver", "euler", "--dt", "1e-9"],
     r"--dt 1e-09 asks for 30,000,000,000 steps per run .*at most 10,000,000 .*--max-steps"),
    (["simulate", "two-link", "--solver", "euler", "--dt", "1e-9", "--t-step", "1"],
     r"--dt 1e-09 asks for 30,000,000,000 steps per run"),
    (["simulate", "two-link", "--solver", "euler", "--dt", "1e-6", "--max-steps", "1e12"],
     r"--dt 1e-06 gives 30,000,001 output points per run .*at most 10,000,000 .*--t-step"),
    (["simulate", "two-link", "--solver", "rk4", "--dt", "1e-5", "--max-memory", "0.01"],
     (r"simulate \(1 run x 3,000,001 output points\) needs about 0.552 GB of memory; the limit is --max-memory "
      r"0.01 GB")),
    (["simulate", "two-link", "--max-memory", "0"], r"--max-memory takes a size in GB, > 0"),
    (["simulate", "two-link", "--max-steps", "0.5"], r"--max-steps takes a step count >= 1"),
    (["sweep", "two-link", "--ic-random", "1000000000", "--max-memory", "16"],
     r"--ic-random 1000000000 \(1,000,000,000 states of 4\) needs about 48 GB of memory; the limit is --max-memory 16 GB"),
    (["sweep", "two-link", "--solver", "euler", "--dt", "1e-7", "--t-final", "10"],
     r"--dt 1e-07 asks for 100,000,000 steps per run"),
    (["sweep", "two-link", "--grid", "k1=1:2:64", "--ic-grid", "q1=-1:1:64", "--chunk-runs", "4096", "--t-step",
      "1e-4", "--t-final", "10", "--max-memory", "1"],
     (r"the sweep \(4,096 runs; 1 chunk\(s\) of 4,096 runs x 100,001 output points in flight\) needs about 68.8 GB "
      r".*--chunk-runs")),
])
def test_what_cannot_fit_is_refused_at_once_naming_the_option(tmp_path, args, pattern):
    extra = ["--out", tmp_path / ("x.csv" if args[0] == "simulate" else "s")]
    t0 = time.perf_counter()
    line = one_error_line(run(*args, *extra))
    assert time.perf_counter() - t0 < 5
    assert re.search(pattern, line), line
    assert not (tmp_path / "s").exists() and not (tmp_path / "x.csv").exists()


def test_the_default_memory_limit_is_half_the_machine(monkeypatch):
    monkeypatch.setattr(cli, "physical_memory", lambda: 16e9)
    lim = cli.limits(None)
    assert lim.memory == 8e9 and "50% of this machine's 16 GB" in lim.memory_text()
    assert cli.limits(2.5).memory == 2.5e9


def test_raising_max_steps_lets_the_run_go(tmp_path):
    base = ["simulate", "scalar-arm", "--solver", "euler", "--dt", "1e-4", "--t-final", "2", "--t-step", "0.5",
            "--out", tmp_path / "e.csv"]
    assert "--max-steps" in one_error_line(run(*base, "--max-steps", "1000"))
    assert run(*base, "--max-steps", "1e5").exit_code == 0


def _interrupt_main_after(seconds: float, cancel: threading.Event) -> list[float]:
    """Send SIGINT to the main thread after ``seconds`` unless ``cancel`` is set first; the
    list gets the time it was sent."""
    sent: list[float] = []

    def go() -> None:
        if cancel.wait(seconds):
            return
        sent.append(time.perf_counter())
        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)

    threading.Thread(target=go, daemon=True).start()
    return sent


@pytest.mark.parametrize("runs, solver, t_final", [
    (1, Euler(dt=1e-6), 1e4),  # one run: it used to run in the calling thread, deaf to Ctrl-C
    (16, Euler(dt=1e-6), 1e4),  # several threads
    (1, Dopri5(rtol=1e-12, atol=1e-14, max_steps=10**12), 1e7),  # adaptive steps
])
def test_ctrl_c_stops_simulate_within_a_second(runs, solver, t_final):
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("Python raises KeyboardInterrupt in the main thread only")
    x0 = np.tile([1.0, 0.0, 0.0], (runs, 1))
    plant, ctrl = L.ScalarArm(), L.BacksteppingScalarArm(law=L.BacksteppingLaw.LYAPUNOV)
    simulate(plant, ctrl, x0, 0.01, solver=Euler(dt=1e-3))  # the same path (lanes for 16 runs) compiled before the clock starts
    cancel = threading.Event()
    sent = _interrupt_main_after(0.5, cancel)
    t0 = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            simulate(plant, ctrl, x0, t_final, solver=solver, t_eval=np.linspace(0, t_final, 11))
    finally:
        cancel.set()  # a simulate that returned must not be followed by a stray SIGINT
    assert sent, f"simulate returned after {time.perf_counter() - t0:.1f} s, before the interrupt"
    assert time.perf_counter() - sent[0] < 1.0


def test_the_stop_flag_is_read_by_the_compiled_runs(monkeypatch):
    """The convention of sim/_kernel.py: an eighth output array, stop[0] != 0, ends every run."""
    import importlib

    from lasalle.sim import _kernel

    S = importlib.import_module("lasalle.sim.simulate")
    plant, ctrl = L.ScalarArm(), L.BacksteppingScalarArm(law=L.BacksteppingLaw.LYAPUNOV)
    seen = {}
    real = S._in_threads

    def pre_stopped(work, B, threads=None, stop=None, **options):
        assert stop is not None and stop.shape == (1,) and stop.dtype == np.int64
        stop[0] = 1
        seen["stop"] = stop
        real(work, B, threads, stop, **options)

    monkeypatch.setattr(S, "_in_threads", pre_stopped)
    tr = simulate(plant, ctrl, np.tile([1.0, 0.0, 0.0], (3, 1)), 1e6, solver=Euler(dt=1e-6),
                  t_eval=np.linspace(0, 1e6, 3))
    assert seen["stop"][0] == 1
    assert np.all(tr.n_steps == 0)  # no run started: each range reads the flag first
    assert _kernel.INTERRUPTED not in (0, 1, 2, 3) and _kernel.STOP_CHECK & (_kernel.STOP_CHECK - 1) == 0


def _cpu_of_other_threads(pid: int) -> float:
    """CPU seconds of the threads of ``pid`` other than its main thread (Linux /proc)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for task in Path(f"/proc/{pid}/task").iterdir():
        if task.name == str(pid):
            continue
        try:
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc to see the kernel running")
def test_ctrl_c_in_a_shell_exits_130_within_a_second_and_writes_nothing(tmp_path):
    out = tmp_path / "long.csv"
    p = subprocess.Popen([sys.executable, "-m", "lasalle", "simulate", "scalar-arm", "--solver", "euler", "--dt", "1e-7",
                          "--t-final", "1e4", "--t-step", "100", "--max-steps", "1e12", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 240
        while _cpu_of_other_threads(p.pid) < 0.5:  # the compiled runs are busy in a worker thread
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "the simulation never started"
            time.sleep(0.05)
        t0 = time.perf_counter()
        p.send_signal(signal.SIGINT)
        first = p.stderr.readline()  # printed once the compiled runs have stopped
        stopped = time.perf_counter() - t0
        _, rest = p.communicate(timeout=30)
        exited = time.perf_counter() - t0
    finally:
        if p.poll() is None:
            p.kill()
    err = first + rest
    assert p.returncode == cli.EXIT_INTERRUPTED, err
    # stopped: milliseconds here; the interpreter's own teardown then takes about 0.4 s
    assert stopped < 1.0 and exited < 3.0, (stopped, exited)
    assert first.startswith("Interrupted: nothing was written") and "Traceback" not in err
    assert not out.exists() and _leftovers(tmp_path) == []


# ---------------------------------------------------------------------------------------------
# Item 12: the user's words
# ---------------------------------------------------------------------------------------------
def test_an_initial_state_beyond_the_bound_names_the_option(tmp_path):
    line = one_error_line(run("simulate", "two-link", "--q0", "1e300", "2", "--out", tmp_path / "x.csv"))
    assert line.startswith("Error: --q0 1e+300 2 (run 0)")
    assert "x0" not in line and "divergence_bound" not in line
    line = one_error_line(run("sweep", "two-link", "--ic-grid", "q1=-1e300:3:4", "--out", tmp_path / "s"))
    assert line.startswith("Error: --ic-grid q1=-1e300:3:4") and "divergence_bound" not in line


def test_a_refused_resume_names_the_setting_that_changed(tmp_path):
    base = ["sweep", "two-link", "--out", tmp_path / "s", "--grid", "k1=1:2:2", "--metrics", "final_error"]
    assert run(*base, "--t-final", "1").exit_code == 0
    line = one_error_line(run(*base, "--t-final", "2"))
    assert "holds a different sweep (t_final (--t-final) changed:" in line, line
    assert "simulate changed" not in line and "t_eval" not in line
    line = one_error_line(run(*base, "--t-final", "1", "--chunk-runs", "1"))
    assert "(chunk_shape (--chunk-runs) changed:" in line, line


def test_the_library_names_the_setting_too(tmp_path):
    from lasalle.sweep import Axis, ICPoints, SweepMismatchError, sweep

    args = (L.ScalarArm(), L.BacksteppingScalarArm(law=L.BacksteppingLaw.LYAPUNOV), [Axis("k", [1.0, 2.0])],
            ICPoints([[1.0, 0.0, 0.0]]), ["final_error"])
    sweep(*args, out=tmp_path / "s", t_final=1.0)
    with pytest.raises(SweepMismatchError, match=r"\(t_eval, t_final changed"):
        sweep(*args, out=tmp_path / "s", t_final=2.0)


@pytest.mark.parametrize("metrics, message", [
    ("", r"--metrics takes a comma-separated list of metrics .*got ''"),
    (" , ", r"--metrics takes a comma-separated list"),
    ("final_error,,peak_u", r"--metrics final_error,,peak_u: a metric name is empty"),
])
def test_empty_metrics_are_refused(tmp_path, metrics, message):
    line = one_error_line(run("sweep", "two-link", "--grid", "k1=1:2:2", "--metrics", metrics, "--out", tmp_path / "s"))
    assert re.search(message, line), line
    assert not (tmp_path / "s").exists()


def test_one_row_and_one_chunk_are_singular(tmp_path):
    r = run("simulate", "two-link", "--solver", "euler", "--dt", "1", "--t-final", "3", "--dq0", "9e5", "9e5",
            "--out", tmp_path / "y.csv")
    assert r.exit_code == cli.EXIT_RUN_FAILED
    assert "(1 row, 1 run)" in r.stdout and "1 rows" not in r.stdout
    r = run("sweep", "two-link", "--grid", "k1=1:2:2", "--t-final", "1", "--metrics", "final_error",
            "--out", tmp_path / "s")
    assert r.exit_code == 0 and "(2 runs in 1 chunk: 1 computed" in " ".join(r.stdout.split())


@pytest.mark.parametrize("args", [["--help"], ["simulate", "rigid-body", "--help"], ["sweep", "rigid-body", "--help"],
                                  ["verify", "two-link", "--help"], ["serve", "--help"], ["report", "--help"]])
def test_help_shows_no_metavar_for_flags(args):
    r = run(*args)
    assert r.exit_code == 0, r.stderr
    assert "<bool>" not in r.stdout and "BOOLEAN" not in r.stdout


def test_a_flag_takes_no_value(tmp_path):
    for given in (["--shadow", "true"], ["--shadow=1"], ["--no-shadow", "0"]):
        line = one_error_line(run("simulate", "rigid-body", "--kinematics", "mrp", *given, "--out", tmp_path / "x.csv"))
        assert "is a flag and takes no value" in line


NOT_ASCII_NUMBERS = ["\uff11", "1_0", "\u0661", "1e", "0x10", "1.2.3", ""]


@pytest.mark.parametrize("text", NOT_ASCII_NUMBERS)
def test_parse_number_takes_ascii_numbers_only(text):
    with pytest.raises(ValueError):
        cli.parse_number(text)


def test_parse_number_takes_what_a_user_writes():
    for text, value in (("1", 1.0), ("-0.5", -0.5), ("+2", 2.0), (".5", 0.5), ("5.", 5.0), ("1e-3", 1e-3),
                        ("2E+2", 200.0), (" 3 ", 3.0)):
        assert cli.parse_number(text) == value
    assert np.isinf(cli.parse_number("-inf")) and np.isnan(cli.parse_number("NaN"))


@pytest.mark.parametrize("text", ["\uff11", "1_0"])
@pytest.mark.parametrize("where", [
    ["simulate", "two-link", "--t-final", "{}"],
    ["simulate", "two-link", "--q0", "1", "{}"],
    ["simulate", "two-link", "--kp", "{}", "10"],
    ["verify", "scalar-arm", "--samples", "{}"],
    ["sweep", "two-link", "--grid", "k1=0.5:{}:8"],
    ["sweep", "two-link", "--grid", "k1=0.5,{}"],
    ["sweep", "two-link", "--ic-grid", "q1=-1:1:{}"],
    ["sweep", "two-link", "--ic-random", "4", "--ic-range", "q1=-1:{}"],
    ["sweep", "two-link", "--chunk-runs", "{}"],
])
def test_full_width_digits_and_underscores_are_not_numbers(tmp_path, text, where):
    args = [a.format(text) for a in where]
    out = tmp_path / ("x.csv" if where[0] == "simulate" else "s")
    line = one_error_line(run(*args, *(["--out", out] if where[0] != "verify" else [])))
    assert "ASCII digits" in line, line
    assert not out.exists()


# ---------------------------------------------------------------------------------------------
# Items 8 and 9 from the command line
# ---------------------------------------------------------------------------------------------
def test_one_gain_on_two_axes_is_refused(tmp_path):
    line = one_error_line(run("sweep", "two-link", "--grid", "k1=1:2:2", "--grid", "k1=1:3:2", "--out", tmp_path / "s"))
    assert "--grid k1 is given twice (k1=1:2:2 and k1=1:3:2)" in line
    line = one_error_line(run("sweep", "two-link", "--ic-grid", "q1=1:2:2", "--ic-grid", "q1=1:3:2",
                              "--out", tmp_path / "s"))
    assert "--ic-grid" in line and "distinct states" in line
    assert not (tmp_path / "s").exists()


# ---------------------------------------------------------------------------------------------
# Item 14: progress in a log; the documented sweep
# ---------------------------------------------------------------------------------------------
def test_sweep_prints_progress_lines_when_stderr_is_not_a_terminal(tmp_path, monkeypatch):
    monkeypatch.setattr(cli_sweep, "PROGRESS_EVERY_S", 0.05)
    r = run("sweep", "two-link", "--grid", "k1=0.5:3:4", "--ic-grid", "q1=-3:3:4", "--ic-grid", "q2=-3:3:4",
            "--chunk-runs", "8", "--t-final", "10", "--metrics", "final_error", "--out", tmp_path / "s")
    assert r.exit_code == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("sweep two-link: ")]
    assert lines, r.stderr
    pattern = (r"sweep two-link: (opening the store|\d+ of 8 chunks \(\d[\d,]* of 64 runs\), "
               r"(first chunk running|[\d,]+ runs/s, about \d+ (s|min|h) left))$")
    assert all(re.fullmatch(pattern, ln) for ln in lines), lines
    assert "━" not in r.stderr  # no progress bar drawn into a log


def test_progress_line_counts_chunks_rate_and_time_left(monkeypatch):
    clock = [100.0]
    monkeypatch.setattr(cli_sweep.time, "perf_counter", lambda: clock[0])
    p = cli_sweep._ProgressLines("two-link", 1000)
    assert p.line() == "sweep two-link: opening the store"
    p.on_chunk(2, 10)
    p.on_runs(200, 1000, "runs")  # two chunks resumed from the store
    assert p.line() == "sweep two-link: 2 of 10 chunks (200 of 1,000 runs), first chunk running"
    clock[0] += 4.0
    p.on_chunk(4, 10)
    p.on_runs(400, 1000, "runs")
    assert p.line() == "sweep two-link: 4 of 10 chunks (400 of 1,000 runs), 50 runs/s, about 12 s left"
    p.on_runs(3, 16, "gain points")
    assert p.line() == "sweep two-link: all chunks stored; verifying 3 of 16 gain points"


def _sweep_command(text: str) -> str:
    m = re.search(r"(lasalle sweep two-link .*?)\n(?:\s*\n|```)", text.replace("$ ", ""), re.DOTALL)
    assert m, "no 'lasalle sweep two-link' example"
    return " ".join(m.group(1).replace("\\\n", " ").split())


def test_the_readme_and_the_sweep_page_show_one_command_and_its_time():
    readme, page = (ROOT / "README.md").read_text(), (ROOT / "docs" / "sweep.md").read_text()
    command = _sweep_command(readme)
    assert command == _sweep_command(page)
    assert "--t-final" in command
    for text in (readme, page):
        flat = " ".join(text.split()).lower()
        assert "on 2 cores it takes about" in flat and "extrapolated" in flat


def test_a_refused_scheduler_is_one_line_at_once_and_leaves_no_store(tmp_path):
    out = tmp_path / "s"
    t0 = time.perf_counter()
    line = one_error_line(run("sweep", "two-link", "--grid", "k1=1:2:2", "--t-final", "1", "--metrics", "final_error",
                              "--scheduler", "tcp://127.0.0.1:1", "--out", out))
    assert time.perf_counter() - t0 < 10, line
    assert "127.0.0.1:1" in line and not out.exists()


def test_a_chunk_size_below_one_names_the_option(tmp_path):
    line = one_error_line(run("sweep", "two-link", "--chunk-runs", "0", "--out", tmp_path / "s"))
    assert line.startswith("Error: --chunk-runs takes a run count >= 1")
