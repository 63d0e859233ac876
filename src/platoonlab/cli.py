"""Command line: a thin layer over the library. Exit codes: 0 ok, 2 bad input, 1 internal error."""

from __future__ import annotations

import errno
import json
import os
import signal
import re
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Optional

import typer
from typer.core import TyperGroup

try:  # typer vendors click since 0.2x
    from typer._click import exceptions as _click_exceptions
except ImportError:  # pragma: no cover - typer on top of an installed click
    from click import exceptions as _click_exceptions

from .core.errors import InputError


def _one_line(text: str) -> str:
    """Keep an error to one line of stderr, whatever the message contains: every line break
    Python knows (\\n, \\r, \\v, \\f, \\x1c-\\x1e, \\x85, \\u2028, \\u2029) becomes a space."""
    return re.sub(r"\s*(?:\r\n|[\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029])+\s*", " ", str(text).strip())


def _command_path(ctx) -> str:
    """``platoonlab run`` (not ``python -m platoonlab.cli run``) for the context of an error."""
    names = []
    while ctx is not None and ctx.parent is not None:
        names.insert(0, ctx.info_name)
        ctx = ctx.parent
    return " ".join(["platoonlab", *names])


class _OneLineErrors(TyperGroup):
    """Report command-line mistakes (unknown option, missing argument, unknown command ...)
    like every other bad input: one ``error:`` line on stderr and exit code 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        global _said_why, _signalled
        _said_why, _signalled = False, None
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except _click_exceptions.NoArgsIsHelpError as exc:  # the help has been printed already
            sys.exit(exc.exit_code)
        except _click_exceptions.ClickException as exc:
            typer.echo(_one_line(f"error: {_command_path(getattr(exc, 'ctx', None))}: {exc.format_message()}"),
                       err=True)
            sys.exit(2 if isinstance(exc, _click_exceptions.UsageError) else exc.exit_code)
        except typer.Abort:
            typer.echo("aborted", err=True)
            sys.exit(1)
        if code == 130 and not _said_why:  # typer's own (silent) Exit(130): Ctrl-C while parsing the options
            _stopped("interrupted")
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(cls=_OneLineErrors, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="platoonlab: simulate, certify and attack-test cooperative driving controllers.")

SetOption = typer.Option(None, "--set", help="override a scenario field, e.g. --set runs=20 or "
                                             "--set network.loss='{type=\"bernoulli\", p=0.2}'")


def _fail_input(exc: InputError) -> None:
    typer.echo(_one_line(f"error: {exc}"), err=True)
    raise typer.Exit(2)


class _Terminated(BaseException):
    """SIGTERM / SIGHUP, raised in the main thread so that every ``finally`` and context
    manager on the way out runs (partial folders and scratch folders are removed)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signal that stopped this command, once one has arrived: a library may wrap the
#: KeyboardInterrupt it raised in an error of its own (pydantic-core builds its validators
#: at import: "SchemaError: ... KeyboardInterrupt"); the CLI still reports the signal.
_signalled: int | None = None


def _on_signal(signum, frame):
    global _signalled
    _signalled = signum
    raise _Terminated(signum)


def _on_interrupt(signum, frame):
    global _signalled
    _signalled = signum
    raise KeyboardInterrupt


def _deliver_again_if_dropped(unraisable) -> bool:
    """Whether ``unraisable`` is a signal's exception the interpreter dropped, now sent again.

    A handler's exception raised inside a callback from C is printed ("Exception ignored on
    calling ctypes callback function") and dropped: LLVM calls numba's object-cache hook
    through ctypes while a kernel compiles, so a Ctrl-C landing there was lost, the run went
    on to exit 0 with a traceback (benchmarks/hostile.py, 2 of 30 SIGINTs). The same signal
    is sent again once the callback has returned (50 ms later, from a helper thread: the
    handler always runs in the main thread), and the dropped one is not printed."""
    kind = unraisable.exc_type
    if kind is None or not issubclass(kind, (KeyboardInterrupt, _Terminated)):
        return False
    signum = getattr(unraisable.exc_value, "signum", None) or _signalled or signal.SIGINT

    def again() -> None:
        time.sleep(0.05)
        os.kill(os.getpid(), signum)

    import threading

    threading.Thread(target=again, daemon=True).start()
    return True


def _keep_dropped_signals() -> None:
    default = sys.unraisablehook

    def hook(unraisable):
        if not _deliver_again_if_dropped(unraisable):
            default(unraisable)
    sys.unraisablehook = hook


_said_why = False  # whether _stopped has said it


def _stopped(message: str) -> None:
    """Say why the run stopped (an interrupt or a termination signal), quietly, once."""
    global _said_why
    _quiet_llvm_finalizers()
    if not _said_why:
        _said_why = True
        typer.echo(message, err=True)


def _quiet_llvm_finalizers() -> None:
    """After an interrupt: an LLVM object that the signal left half-made, in the middle
    of a first compilation, fails in its finalizer at exit ("Exception ignored in
    ObjectRef.__del__"). That is the interrupt's echo, not a fault: it is not printed."""
    default = sys.unraisablehook

    def hook(unraisable):
        if (getattr(unraisable.object, "__module__", None) or "").startswith("llvmlite"):
            return
        default(unraisable)
    sys.unraisablehook = hook


#: OSError numbers a user can cause or fix (full disk, permissions, read-only file system ...): exit 2.
_USER_OS_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS, errno.ENAMETOOLONG,
                   errno.ENOTDIR, errno.EISDIR, errno.EMFILE}


def _guard(fn):
    """Map user errors to exit 2 and internal faults to exit 1 (one line unless debugging)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except InputError as exc:
            _fail_input(exc)
        except typer.Exit:
            raise
        except KeyboardInterrupt:
            _stopped("interrupted")
            raise typer.Exit(130)
        except _Terminated as exc:
            _stopped(f"terminated by signal {exc.signum}")
            raise typer.Exit(128 + exc.signum)
        except OSError as exc:
            if exc.errno not in _USER_OS_ERRORS or os.environ.get("PLATOONLAB_DEBUG"):
                raise
            where = f"{exc.filename}: " if exc.filename else ""
            typer.echo(_one_line(f"error: {where}{exc.strerror or exc} (nothing was left half-written)"), err=True)
            raise typer.Exit(2)
        except MemoryError as exc:  # a job larger than the estimates foresaw: the user's to shrink
            if os.environ.get("PLATOONLAB_DEBUG"):
                raise
            typer.echo(_one_line(f"error: not enough memory: {exc} (nothing was left half-written)"), err=True)
            raise typer.Exit(2)
        except BrokenPipeError:  # e.g. `platoonlab list | head -1`: the reader went away, not a fault
            try:
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            except (OSError, ValueError):
                pass
            raise typer.Exit(1)
        except Exception as exc:  # noqa: BLE001 - the last line of defence
            if _signalled is not None:  # the signal's exception, wrapped by a library
                _stopped("interrupted" if _signalled == signal.SIGINT else f"terminated by signal {_signalled}")
                raise typer.Exit(130 if _signalled == signal.SIGINT else 128 + _signalled) from None
            if os.environ.get("PLATOONLAB_DEBUG"):
                raise
            if isinstance(getattr(exc, "__cause__", None), OSError) and exc.__cause__.errno in _USER_OS_ERRORS:
                cause = exc.__cause__  # e.g. pyarrow's ArrowIOError from a full disk
                typer.echo(_one_line(f"error: {cause.strerror or cause} (nothing was left half-written)"), err=True)
                raise typer.Exit(2)
            typer.echo(_one_line(f"internal error: {type(exc).__name__}: {exc} "
                                 "(set PLATOONLAB_DEBUG=1 for a traceback)"), err=True)
            raise typer.Exit(1)

    return wrapper


class _LazyProgress:
    """A rich progress bar that appears only once a run has taken more than a second."""

    def __init__(self, label: str):
        self.label = label
        self.start = time.perf_counter()
        self.bar = None
        self.task = None

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if time.perf_counter() - self.start < 1.0 or not sys.stderr.isatty():  # piped: the phase's line
                return
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                                TimeRemainingColumn(), transient=True, console=Console(stderr=True))
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total)
        self.bar.update(self.task, completed=done, total=total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


class _Phase:
    """A phase without steps to count (simulation, plots, report, certificates): on a terminal
    a spinner with the elapsed time once it has taken more than a second (none with
    ``spinner=False``: a progress bar shows the phase); piped, one line on stderr for each
    phase that took a second or more, written when it ends: "drawing ... 1.2 s". A shorter
    phase, and one that fails or is interrupted, writes nothing, so that a bad input (found
    after a phase) and an interrupt are still the only line (exit 2, exit 130)."""

    LONG = 1.0  # [s] a phase worth a line of its own, piped

    def __init__(self, label: str, spinner: bool = True, inline: bool = True):
        self.label = label
        self.spinner = spinner
        self._status = None
        self._timer = None
        self._start = 0.0

    def _show(self) -> None:
        from rich.console import Console

        self._status = Console(stderr=True).status(f"{self.label} ...")
        self._status.start()

    def __enter__(self) -> "_Phase":
        import threading

        self._start = time.perf_counter()
        if sys.stderr.isatty() and self.spinner:
            self._timer = threading.Timer(self.LONG, self._show)
            self._timer.daemon = True
            self._timer.start()
        return self

    def __exit__(self, kind, *exc) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer.join()
        if self._status is not None:
            self._status.stop()
        took = time.perf_counter() - self._start
        if sys.stderr.isatty() or kind is not None or took < self.LONG:
            return
        sys.stderr.write(f"{self.label} ... {took:.1f} s\n")
        sys.stderr.flush()


def _require_utf8(text, field: str) -> None:
    """Arguments that are not valid UTF-8 reach Python as lone surrogates: refuse them now,
    not when they are written out after the simulation."""
    try:
        str(text).encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(f"{str(text).encode('utf-8', 'backslashreplace').decode()!r} is not valid UTF-8",
                         field=field) from None


def _prepare(target: str, overrides, command: str):
    """Load the scenario and refuse, before any work, what its kind cannot do here:
    an unsupported command (exit 2) or a missing optional package (exit 2, with pip command)."""
    from .kinds import check_requirements, kind_of, require_command
    from .scenario.load import load

    for item in overrides or []:
        _require_utf8(item, "--set")
    _require_utf8(target, "scenario")
    loaded = load(target, overrides or [])
    kind = kind_of(loaded.scenario)
    require_command(kind, command, loaded.source)
    check_requirements(kind.requirements(loaded.scenario), loaded.source)
    check_requirements(kind.command_requirements(command), loaded.source)
    return loaded, kind


def _version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"platoonlab {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the version and exit")) -> None:
    """platoonlab: simulate, certify and attack-test cooperative driving controllers."""


@app.command()
@_guard
def run(
    target: str = typer.Argument(..., help="scenario file, or the name of a built-in scenario"),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="run folder (default runs/NAME-TIMESTAMP)"),
    set_: Optional[list[str]] = SetOption,
    force: bool = typer.Option(False, "--force", help="replace an existing run folder"),
    no_report: bool = typer.Option(False, "--no-report", help="skip plots and report.html"),
    static: bool = typer.Option(False, "--static", help="also a PNG of every figure and the animation as a video "
                                                          "(for papers and slides; the page draws its own)"),
    with_certificate: bool = typer.Option(False, "--certify",
                                          help="also certify the delay bounds (certificate/ and a report section)"),
):
    """Simulate a scenario and write its run folder (results, metrics, plots, report)."""
    from .kinds import check_requirements, require_command
    from .run.folders import atomic_folder
    from .run.pipeline import execute, write_into
    from .run.sink import ParquetSink

    loaded, kind = _prepare(target, set_, "run")
    sc = loaded.scenario
    if with_certificate:
        require_command(kind, "certify", loaded.source)
        check_requirements(kind.command_requirements("certify"), loaded.source)
    if out is None:
        out = Path("runs") / f"{sc.name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    _require_utf8(out, "--out")
    failure = None
    with atomic_folder(out, force) as tmp:  # claimed now: a second run on --out is refused at once
        label = f"{sc.name} ({sc.runs} run{'s' if sc.runs > 1 else ''})"
        progress = _LazyProgress(label)
        try:
            with _Phase(f"simulating {label}", spinner=False), ParquetSink(tmp) as sink:
                execution = execute(loaded, progress, sink, folder=tmp)
        finally:
            progress.close()
        if with_certificate:
            with _Phase("certifying", inline=False):
                failure = _certify_into(loaded, execution, tmp)
        with _Phase("writing the run folder"):
            write_into(tmp, loaded, execution, report=False)
        if not no_report:
            from .run.render import write_report

            with _Phase("drawing plots and report.html"):
                write_report(tmp, static=static)
    for line in execution.summary:
        typer.echo(line)
    for line in _verdict_lines(out):
        typer.echo(line)
    typer.echo(f"  results: {out}" + ("" if no_report else f"  report: {out / 'report.html'}"))
    if failure is not None:  # the run folder is kept; the certificate's failure is the exit code
        raise failure


def _verdict_lines(folder: Path) -> list[str]:
    """What happened, as the page's verdict says it (from the folder's manifest and metrics)."""
    from .report.page import load_json
    from .report.verdict import verdict, verdict_lines

    manifest = load_json(Path(folder) / "manifest.json")
    return verdict_lines(verdict(manifest, load_json(Path(folder) / "metrics.json"))) if isinstance(manifest, dict) \
        else []


def _certify_into(loaded, execution, folder: Path):
    """Certify into ``folder/certificate`` and print the findings; a failure is returned (to be
    raised once the run folder is written), not raised: the simulation is not thrown away."""
    from .run.certify import certify_scenario, write_certificate_files

    try:
        result = certify_scenario(loaded, say=typer.echo)
    except InputError as exc:
        typer.echo(_one_line(f"certificate failed: {exc} (the run folder is kept)"), err=True)
        return typer.Exit(2)
    except Exception as exc:  # noqa: BLE001 - reported, the run folder still written
        if os.environ.get("PLATOONLAB_DEBUG"):
            raise
        typer.echo(_one_line(f"internal error: certificate failed: {type(exc).__name__}: {exc} "
                             "(the run folder is kept)"), err=True)
        return typer.Exit(1)
    for finding in result["findings"]:
        typer.echo(f"  FINDING: {finding}", err=True)
    write_certificate_files(result, folder / "certificate")
    return None


@app.command()
@_guard
def compare(
    target: str = typer.Argument(..., help="scenario file or built-in name"),
    controller: list[str] = typer.Option(..., "--controller", "-c",
                                         help="acc, cacc, ploeg, flatbed, consensus or scenario (repeat)"),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="folder (default runs/NAME-compare-TIMESTAMP)"),
    set_: Optional[list[str]] = SetOption,
    force: bool = typer.Option(False, "--force", help="replace an existing folder"),
):
    """Run several controllers on one scenario: metrics table and overlaid plots."""
    from .run.compare import compare as run_compare

    loaded, _ = _prepare(target, set_, "compare")
    if out is None:
        out = Path("runs") / f"{loaded.scenario.name}-compare-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    _require_utf8(out, "--out")
    phases = []

    def progress(name: str) -> None:  # one phase per controller, then the comparison page
        if phases:
            phases[-1].__exit__(None, None, None)
        phases.append(_Phase(f"running {name} and its report" if name != "report" else "drawing the comparison"))
        phases[-1].__enter__()

    try:
        folder = run_compare(loaded, controller, out, force=force, progress=progress)
    finally:
        if phases:
            phases[-1].__exit__(*sys.exc_info())
    typer.echo((folder / "compare.md").read_text(), nl=False)
    from .report.compare import compare_verdict
    from .report.verdict import verdict_lines

    summary = json.loads((folder / "compare.json").read_text())
    for line in verdict_lines(compare_verdict(summary["scenario"], summary["metrics"])):
        typer.echo(line)
    typer.echo(f"report: {folder / 'report.html'}")


class _UnitProgress:
    """One bar over a campaign's units, with the rate and the time remaining (stderr)."""

    def __init__(self, label: str):
        self.label = label
        self.bar = None
        self.task = None

    def __call__(self, done: int, total: int, where: str) -> None:
        if self.bar is None:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
                TimeRemainingColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("units"), TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(),
                                console=Console(stderr=True), transient=False)
            self.bar.console.print(f"{self.label} on {where}")
            self.bar.start()
            self.task = self.bar.add_task("sweep", total=total, completed=done)
        self.bar.update(self.task, completed=done, total=total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


class _StepBar:
    """A rich progress bar over the certify steps (stderr, only on a terminal)."""

    def __init__(self):
        self.bar = self.task = None

    def __call__(self, done: int, total: int, label: str) -> None:
        if not sys.stderr.isatty():
            return
        if self.bar is None:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("certify"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                                TextColumn("{task.description}"), TimeElapsedColumn(),
                                console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task(label, total=total)
        self.bar.update(self.task, completed=done, total=total, description=label)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


@app.command()
@_guard
def sweep(
    target: str = typer.Argument(..., help="scenario file or built-in name (its \\[sweep] table, or --vary)"),
    vary: Optional[list[str]] = typer.Option(None, "--vary", help="KEY=V1,V2,... values as in --set (repeat; "
                                                                 "replaces the file's \\[sweep] axes)"),
    zipped: bool = typer.Option(False, "--zip", help="the i-th values of every axis together (default: the grid)"),
    runs: Optional[int] = typer.Option(None, "--runs", help="Monte Carlo runs per point (default: the scenario's)"),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="campaign folder (default runs/NAME-sweep)"),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", help="local worker processes (default: every core)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="a Dask scheduler, tcp://HOST:PORT"),
    resume: bool = typer.Option(False, "--resume", help="run only the units the folder lacks (the default "
                                                        "whenever it holds the same campaign)"),
    force: bool = typer.Option(False, "--force", help="replace another campaign in --out"),
    chunk: Optional[int] = typer.Option(None, "--chunk", help="runs per work unit (default 100)"),
    timeseries: Optional[float] = typer.Option(None, "--timeseries",
                                               help="also keep every run's time series, every this many s"),
    plot: Optional[list[str]] = typer.Option(None, "--plot", help="a metric to plot against each parameter (repeat)"),
    set_: Optional[list[str]] = SetOption,
):
    """Sweep a scenario over a grid of values x runs per point: summary with intervals, plots, report."""
    from .campaign import build_campaign, make_backend, run_campaign
    from .kinds import check_requirements, get_kind, require_command

    for item in (vary or []) + (set_ or []):
        _require_utf8(item, "--vary")
    _require_utf8(target, "scenario")
    # Options checked before the first phase: a bad one is then the only line printed.
    if jobs is not None and scheduler is None and jobs < 1:
        raise InputError("must be at least 1", field="--jobs")
    if scheduler is not None:  # a bad address is known in a second
        from .campaign.backends import check_address

        check_address(scheduler)
    from .analysis.metrics import METRICS
    from .campaign.plots import DEFAULT_METRICS

    known = set(DEFAULT_METRICS) | set(METRICS) | {"false_positives", "energy", "cleared", "conflicts_baseline",
                                                   "energy_baseline", "settled_before_first_entry", "pdr"}
    for name in plot or []:
        if name not in known:
            raise InputError(f"unknown metric {name!r} (known: {', '.join(sorted(known))})", field="--plot")
    with _Phase("checking every point"):
        campaign = build_campaign(target, vary, zipped or None, runs, chunk, timeseries, set_ or [])
    for name in campaign.plot_metrics or []:
        if name not in known:
            raise InputError(f"unknown metric {name!r} (known: {', '.join(sorted(known))})", field="sweep.plot",
                             source=campaign.source)
    plot = plot or campaign.plot_metrics
    kind = get_kind(campaign.kind)
    require_command(kind, "run", campaign.source)
    if out is None:
        out = Path("runs") / f"{campaign.base.get('name', 'campaign')}-sweep"
    _require_utf8(out, "--out")
    backend = make_backend(jobs, scheduler)
    progress = _UnitProgress(f"{len(campaign.points)} points x {campaign.runs} runs")
    try:
        with _Phase(f"sweeping {len(campaign.points)} points x {campaign.runs} runs", spinner=False):
            result = run_campaign(campaign, out, backend, force=force, resume=resume, progress=progress,
                                  plot_metrics=plot)
    finally:
        progress.close()
        backend.close()
    rate = f", {result.runs_ran / result.elapsed:.0f} runs/s" if result.ran and result.elapsed > 0 else ""
    typer.echo(f"{len(campaign.points)} points x {campaign.runs} runs: {result.ran} units run, "
               f"{result.skipped} already done, in {result.elapsed:.1f} s on {result.backend}{rate}")
    from .campaign.report import sweep_verdict
    from .report.verdict import verdict_lines

    for line in verdict_lines(sweep_verdict(campaign, result.rows, plot)):
        typer.echo(line)
    typer.echo(f"  summary: {out / 'summary.csv'}  report: {out / 'report.html'}")


@app.command()
@_guard
def certify(
    target: str = typer.Argument(..., help="scenario file or built-in name (adaptive-sync, linear-consensus, "
                                           "resilient-consensus, the PLEXE laws)"),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="folder for certificate.json and plots"),
    set_: Optional[list[str]] = SetOption,
    tau: float = typer.Option(0.15, "--tau", help="delay bound for the L2 gain and string stability \\[s]"),
    horizon: float = typer.Option(300.0, "--horizon", help="simulated horizon of the margin simulations \\[s]"),
    gains: str = typer.Option("initial", "--gains", help="initial, final (of a run) or box (initial..final)"),
    grouping: str = typer.Option("single", "--grouping",
                                 help="delays: single (one on every link), common (one per kind), per-link"),
    printed: bool = typer.Option(False, "--printed", help="also evaluate the seed's Theorems 1-3 as transcribed "
                                                         "(not sound: never counted as certificates)"),
    empirical: bool = typer.Option(False, "--empirical", help="also search the empirical margins by simulation "
                                                             "(constant, sinusoid, sawtooth; minutes)"),
    l2_bound: bool = typer.Option(False, "--l2-bound", help="also bound the L2 gain over time-varying delays "
                                                           "(the reference LMI of the whole platoon)"),
    force: bool = typer.Option(False, "--force", help="replace an existing folder"),
):
    """Delay bounds, each against the exact margin of its delay class (docs/certificates.md)."""
    from .run.certify import certify_scenario, write_certificate_files
    from .run.folders import atomic_folder

    loaded, _ = _prepare(target, set_, "certify")
    if tau <= 0:
        raise InputError("must be > 0", field="--tau")
    if horizon <= 0:
        raise InputError("must be > 0", field="--horizon")
    bar = _StepBar()
    options = {"printed": printed, "empirical": empirical, "l2_bound": l2_bound, "progress": bar}
    try:
        if out is None:
            with _Phase("certifying", spinner=False, inline=False):
                result = certify_scenario(loaded, tau, horizon, gains, grouping, say=typer.echo, **options)
        else:
            _require_utf8(out, "--out")
            with atomic_folder(out, force) as tmp:  # claimed before the computation, not after
                with _Phase("certifying", spinner=False, inline=False):
                    result = certify_scenario(loaded, tau, horizon, gains, grouping, say=typer.echo, **options)
                write_certificate_files(result, tmp)
    finally:
        bar.close()
    for finding in result["findings"]:
        typer.echo(f"  FINDING: {finding}", err=True)
    if out is not None:
        typer.echo(f"  written: {out / 'certificate.json'}")


@app.command()
@_guard
def tune(
    target: str = typer.Argument(..., help="scenario file or built-in name (a controller with a linear form)"),
    out: Path = typer.Option(..., "--out", "-o", help="folder for tuned.toml, tune.json, report.html"),
    objective: str = typer.Option("delay-margin", "--objective", help="delay-margin, string, tracking or pareto"),
    params: Optional[str] = typer.Option(None, "--params", help="keys to tune, comma separated "
                                                                "(default: every gain of the controller)"),
    bounds: Optional[list[str]] = typer.Option(None, "--bounds", help="KEY=LOW:HIGH search bounds (repeat)"),
    constraint: Optional[list[str]] = typer.Option(None, "--constraint", help="string-stable, tracking, u-max "
                                                   "(repeat; default string-stable and tracking)"),
    budget: float = typer.Option(30.0, "--budget", help="wall time of the search \\[s]"),
    tau: Optional[float] = typer.Option(None, "--tau", help="nominal delay \\[s] (default: from the network)"),
    runs: int = typer.Option(20, "--runs", help="Monte Carlo runs per gain set in the verification (0: none)"),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", help="local worker processes of the verification"),
    set_: Optional[list[str]] = SetOption,
    force: bool = typer.Option(False, "--force", help="replace an existing folder"),
):
    """Search gains for the exact delay margin and string stability, verify them (docs/tune.md)."""
    from .campaign import make_backend
    from .run.folders import atomic_folder
    from .tune.run import check_options, tune_scenario, write_tune_folder

    names = [p.strip() for p in params.split(",")] if params else None
    check_options(objective, constraint or [], budget, tau, runs)
    if jobs is not None and jobs < 1:
        raise InputError("must be at least 1", field="--jobs")
    _require_utf8(out, "--out")
    loaded, _ = _prepare(target, set_, "run")
    with atomic_folder(out, force) as tmp:
        with _Phase("tuning", spinner=False):
            result = tune_scenario(loaded, objective, names, bounds, constraint, budget, tau, say=typer.echo)
        backend = make_backend(jobs, None) if runs > 0 else None
        try:
            with _Phase("verifying"):
                write_tune_folder(result, loaded, tmp, runs, backend, say=typer.echo)
        finally:
            if backend is not None:
                backend.close()
    c = result["claims"]
    typer.echo(f"  exact margin {c['exact_margin']:.4f} s (was {c['exact_margin_original']:.4f} s), string margin "
               f"{c['string_margin']:.4f} s, amplification {c['string_amplification']:.4f} at "
               f"{result['nominal_delay']:g} s")
    typer.echo(f"  written: {out / 'tuned.toml'}  {out / 'tune.json'}  {out / 'report.html'}")


@app.command()
@_guard
def validate(
    target: str = typer.Argument(..., help="scenario file or built-in name"),
    set_: Optional[list[str]] = SetOption,
):
    """Check a scenario (schema, links, data files, optional packages) without running it."""
    from .core.resources import check_resources
    from .core.scale import check_scenario

    loaded, kind = _prepare(target, set_, "validate")
    check_scenario(kind, loaded)
    kind.check(loaded)
    footprint = kind.footprint(loaded)
    if footprint is not None:  # what a run into the default folder (runs/) would refuse
        default = Path("runs").absolute()
        while not default.exists():
            default = default.parent
        try:
            check_resources(footprint, loaded.scenario.runs, default, field="runs")
        except InputError as exc:
            raise exc.located(source=loaded.source) from None
    typer.echo(f"{loaded.source}: ok ({loaded.scenario.name}, {kind.name})")


@app.command("list")
@_guard
def list_(components: bool = typer.Option(False, "--components",
                                          help="list the registered components (built-in and installed) instead")):
    """List the built-in scenarios with a one-line description (or the components)."""
    if components:
        _list_components()
        return
    from .scenario.load import library_names, load

    names = library_names()
    width = max(len(n) for n in names)
    for name in names:
        sc = load(name).scenario
        typer.echo(f"{name:<{width}}  {sc.kind:<8}  {sc.description}")


def _list_components() -> None:
    """Every component kind: its registered types, where each comes from and where it runs."""
    from .components import registry

    for kind in registry.KINDS.values():
        typer.echo(f"{kind.name} ({kind.field}; entry points: {kind.group}"
                   + ("" if kind.open else "; built-ins only so far") + ")")
        rows = registry.entries(kind.name)
        width = max([len(e.type) for e in rows] + [4])
        for entry in rows:
            summary = entry.summary
            if entry.origin != "built-in" and not summary:
                try:  # an installed component says what it is itself
                    summary = getattr(registry.load_target(entry.target), "summary", "") or entry.target
                except registry.ComponentLoadError as exc:
                    summary = f"cannot be loaded: {exc}"
            typer.echo(f"  {entry.type:<{width}}  {entry.origin:<20}  {entry.engine:<8}  {summary}")
        for entry in registry.shadowed(kind.name):
            typer.echo(f"  {entry.type:<{width}}  {entry.origin:<20}  (not used: a built-in has this name)")
    typer.echo('a scenario can also name one directly: type = "python", entry = "module:Class" (docs/extending.md)')


@app.command()
@_guard
def show(name: str = typer.Argument(..., help="built-in scenario name")):
    """Print a built-in scenario, to start a new one from."""
    from .scenario.load import library_text

    typer.echo(library_text(name), nl=False)


@app.command()
@_guard
def schema(out: Optional[Path] = typer.Option(None, "--out", "-o", help="write to a file instead of stdout"),
           kind: str = typer.Option("platoon", "--kind", help="the scenario kind: platoon, junction ...")):
    """Export the scenario JSON Schema of a kind (for editors)."""
    from .kinds import get_kind

    Scenario = get_kind(kind, field="--kind").schema  # noqa: N806
    text = json.dumps(Scenario.model_json_schema(), indent=2) + "\n"
    if out is None:
        typer.echo(text, nl=False)
    else:
        try:
            out.write_text(text)
        except OSError as exc:
            raise InputError(f"cannot write: {exc.strerror or exc}", source=str(out), field="--out") from None


@app.command()
@_guard
def deploy(
    target: str = typer.Argument(..., help="scenario file, or the name of a built-in scenario"),
    out: Path = typer.Option(..., "--out", "-o", help="run folder to write"),
    duration: Optional[float] = typer.Option(None, "--duration", help="run length in seconds (default: the scenario's)"),
    plant: str = typer.Option("sim", "--plant", help="what each vehicle drives: sim (its own model, in the loop), "
                                                      "sumo (its vehicle in one SUMO world, over TraCI), "
                                                      "ros2 (a TurtleBot3 on the DDS domain $ROS_DOMAIN_ID), "
                                                      "ros2-sim (the same, simulated robots started here)"),
    vehicles: Optional[str] = typer.Option(None, "--vehicles", help="the vehicles run here, e.g. 0,1,2 (default all)"),
    peers: Optional[Path] = typer.Option(None, "--peers", help="TOML file: a vehicles table (index = "
                                                                "\"host:port\"), start_at, netns (default: "
                                                                "loopback, free ports; docs/deploy.md)"),
    fault: Optional[list[str]] = typer.Option(None, "--fault", help="kill:V@T, freeze:V@T+D, late:V+L, "
                                                                    "duplicate:V, reorder:V, clock:V+X (repeatable)"),
    rt_priority: int = typer.Option(0, "--rt-priority", help="SCHED_FIFO priority of the vehicle processes "
                                                             "(needs root; 0: the normal scheduler)"),
    auth: bool = typer.Option(False, "--auth", help="sign and check every beacon (HMAC-SHA256, a key of the run "
                                                    "the attacker does not have)"),
    sign: bool = typer.Option(False, "--sign", help="per-sender keys: every beacon signed with its sender's own "
                                                    "Ed25519 key and checked against it (needs cryptography)"),
    stolen_key: Optional[int] = typer.Option(None, "--stolen-key", help="with --sign: the attacker process holds "
                                                                        "this vehicle's private key"),
    flood_rate: float = typer.Option(20000.0, "--flood-rate", help="a dos attack's datagrams per second and "
                                                                   "target, sent by the attacker process"),
    set_: Optional[list[str]] = SetOption,
    force: bool = typer.Option(False, "--force", help="replace an existing run folder"),
    no_report: bool = typer.Option(False, "--no-report", help="skip plots and report.html"),
):
    """Run a scenario deployed: one OS process per vehicle on wall-clock time, beacons over UDP.
    The scenario's falsification, replay and dos attacks are made by an attacker process of their own."""
    from .deploy.faults import parse_fault
    from .deploy.launcher import DeployOptions, deploy as run_deployed

    loaded, kind = _prepare(target, set_, "run")
    if kind.name not in ("platoon", "junction"):
        raise InputError("deploy runs platoon and junction scenarios only", field="kind", source=loaded.source)
    n = loaded.scenario.platoon.followers + 1 if kind.name == "platoon" else kind.vehicle_count(loaded.scenario)
    chosen = None
    if vehicles is not None:
        try:
            chosen = [int(v) for v in vehicles.split(",") if v.strip()]
        except ValueError:
            raise InputError(f"{vehicles!r} is not a comma-separated list of vehicle indices",
                             field="--vehicles") from None
    faults = []
    for text in fault or []:
        try:
            faults.append(parse_fault(text, n))
        except ValueError as exc:
            raise InputError(str(exc), field="--fault") from None
    if not 0 <= rt_priority <= 99:
        raise InputError("must be 0..99", field="--rt-priority")
    _require_utf8(out, "--out")
    options = DeployOptions(duration=duration, plant=plant, vehicles=chosen, peers=peers, faults=faults,
                            rt_priority=rt_priority, auth=auth, flood_rate=flood_rate, sign=sign,
                            stolen_key=stolen_key)
    folder, outcome = run_deployed(target, out, options, overrides=set_, force=force, report=not no_report,
                                   say=lambda line: typer.echo(line, err=True))
    for line in outcome["summary"]:
        typer.echo(line)
    typer.echo(f"  results: {folder}" + ("" if no_report else f"  report: {folder / 'report.html'}"))
    if outcome["interrupted"]:
        _stopped("interrupted: the folder holds every step the vehicles logged")
        raise typer.Exit(130)


@app.command()
@_guard
def report(run_dir: Path = typer.Argument(..., help="a run folder written by `platoonlab run`"),
           static: bool = typer.Option(False, "--static", help="also a PNG of every figure and the animation as "
                                                                 "a video (for papers and slides)")):
    """Re-render the plots and report.html of a run folder (of any kind) from its files."""
    from .run.render import write_report

    if (run_dir / "campaign.json").is_file() and not (run_dir / "manifest.json").exists():
        raise InputError(f"a sweep folder, not a run folder: its page {run_dir / 'report.html'} is the sweep's; "
                         f"to draw it again run the same sweep command with --out {run_dir} (its finished units "
                         "are not run again)", source=str(run_dir))
    with _Phase("drawing plots and report.html"):
        path = write_report(run_dir, static=static)
    typer.echo(f"report: {path}")


def main() -> None:
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _on_signal)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not where the caller ignores it
        signal.signal(signal.SIGINT, _on_interrupt)
    _keep_dropped_signals()
    try:
        app()
    except _Terminated as exc:  # between commands' guards (e.g. while importing)
        _stopped(f"terminated by signal {exc.signum}")
        sys.exit(128 + exc.signum)
    except KeyboardInterrupt:
        _stopped("interrupted")
        sys.exit(130)
    finally:  # the command is over (its folder in place or removed): a signal now would only cut the exit
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, signal.SIG_IGN)


if __name__ == "__main__":
    sys.exit(main())
