"""Command line: a thin layer over the library. Exit codes: 0 ok, 2 bad input, 1 internal error."""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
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
    """Keep an error to one line of stderr, whatever the message contains."""
    return re.sub(r"\s*[\r\n]+\s*", " ", str(text).strip())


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
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(cls=_OneLineErrors, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="platoonlab: simulate, certify and attack-test cooperative driving controllers.")

SetOption = typer.Option(None, "--set", help="override a scenario field, e.g. --set network.loss.p=0.2")


def _fail_input(exc: InputError) -> None:
    typer.echo(_one_line(f"error: {exc}"), err=True)
    raise typer.Exit(2)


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
            typer.echo("interrupted", err=True)
            raise typer.Exit(130)
        except BrokenPipeError:  # e.g. `platoonlab list | head -1`: the reader went away, not a fault
            try:
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            except (OSError, ValueError):
                pass
            raise typer.Exit(1)
        except Exception as exc:  # noqa: BLE001 - the last line of defence
            if os.environ.get("PLATOONLAB_DEBUG"):
                raise
            typer.echo(_one_line(f"internal error: {type(exc).__name__}: {exc} "
                                 "(set PLATOONLAB_DEBUG=1 for a traceback)"), err=True)
            raise typer.Exit(1)

    return wrapper


class _LazyProgress:
    """A rich progress bar that appears only once a run has taken more than a second."""

    def __init__(self, total: int, label: str):
        self.total, self.label = total, label
        self.start = time.perf_counter()
        self.bar = None
        self.task = None

    def __call__(self, step: int) -> None:
        if self.bar is None:
            if time.perf_counter() - self.start < 1.0:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                                TimeRemainingColumn(), transient=True)
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=self.total)
        self.bar.update(self.task, completed=step)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


@app.command()
@_guard
def run(
    target: str = typer.Argument(..., help="scenario file, or the name of a built-in scenario"),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="run folder (default runs/NAME-TIMESTAMP)"),
    set_: Optional[list[str]] = SetOption,
    force: bool = typer.Option(False, "--force", help="replace an existing run folder"),
    no_report: bool = typer.Option(False, "--no-report", help="skip plots and report.html"),
    with_certificate: bool = typer.Option(False, "--certify",
                                          help="also certify the delay bounds (certificate/ and a report section)"),
):
    """Simulate a scenario and write its run folder (results, metrics, plots, report)."""
    from .run.results import write_run_folder
    from .run.runner import execute
    from .scenario.load import load

    loaded = load(target, set_ or [])
    sc = loaded.scenario
    if out is None:
        out = Path("runs") / f"{sc.name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    _check_out(out, force)
    if with_certificate and getattr(sc, "kind", "platoon") != "platoon":
        raise InputError("--certify covers platoon scenarios only", source=loaded.source, field="--certify")
    if getattr(sc, "kind", "platoon") == "junction":
        return _run_junction(loaded, out, force, no_report)
    steps = int(round(sc.simulation.duration / sc.simulation.dt))
    progress = _LazyProgress(steps, f"{sc.name} ({sc.runs} run{'s' if sc.runs > 1 else ''})")
    try:
        output = execute(loaded, progress=progress)
    finally:
        progress.close()
    with tempfile.TemporaryDirectory() as scratch:
        if with_certificate:
            from .run.certify import certify_scenario, write_certificate_files

            result = certify_scenario(loaded, say=typer.echo)
            output.extra_dirs["certificate"] = write_certificate_files(result, Path(scratch) / "certificate")
        folder = write_run_folder(output, out, force=force, report=not no_report)
    metrics = json.loads((folder / "metrics.json").read_text())["overall"]
    typer.echo(f"{sc.name}: simulated {sc.runs} x {steps} steps in {output.elapsed:.2f} s")
    typer.echo("  max |spacing error| {} m, min gap {} m, collisions {}".format(
        _num(metrics.get("spacing_error_max")), _num(metrics.get("min_gap")), metrics.get("collisions")))
    typer.echo(f"  results: {folder}" + ("" if no_report else f"  report: {folder / 'report.html'}"))


def _run_junction(loaded, out: Path, force: bool, no_report: bool) -> None:
    from .junction.run import execute_junction, write_junction_folder

    output = execute_junction(loaded)
    folder = write_junction_folder(output, out, force=force, report=not no_report)
    m = output.metrics["overall"]
    sc = loaded.scenario
    typer.echo(f"{sc.name}: {sc.runs} run{'s' if sc.runs > 1 else ''} in {output.elapsed:.2f} s")
    typer.echo(f"  conflicts {m['conflicts']}, min crossing gap {_num(m.get('min_crossing_gap'))} s, "
               f"mean delay {_num(m.get('mean_delay'))} s")
    typer.echo(f"  results: {folder}" + ("" if no_report else f"  report: {folder / 'report.html'}"))


def _num(value) -> str:
    """A metric for the summary line; metrics.json holds null where the run gave NaN (diverged)."""
    return "n/a" if value is None else f"{value:.3f}"


def _check_out(out: Path, force: bool, marker: str = "manifest.json", kind: str = "run") -> None:
    """Refuse an unusable --out before simulating, rather than failing after the run.

    ``marker``: the file that identifies a folder this command wrote (and may replace)."""
    if out.name in ("", ".", ".."):  # the folder is replaced by renaming a sibling into place
        raise InputError("must name a new folder, not . or ..", source=str(out), field="--out")
    if out.exists() or out.is_symlink():
        if not force:
            raise InputError("already exists (use --force to replace it)", source=str(out), field="--out")
        if not out.is_dir() or out.is_symlink():
            raise InputError("exists and is not a folder; refusing to replace it", source=str(out), field="--out")
        if any(out.iterdir()) and not (out / marker).is_file():
            raise InputError(f"exists and is not a {kind} folder (no {marker}); refusing to replace it",
                             source=str(out), field="--out")
    ancestor = out.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"{ancestor} is not a folder", source=str(out), field="--out")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"cannot write in {ancestor}", source=str(out), field="--out")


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
    from .scenario.load import load

    loaded = load(target, set_ or [])
    if out is None:
        out = Path("runs") / f"{loaded.scenario.name}-compare-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    _check_out(out, force, "compare.json", "comparison")
    folder = run_compare(loaded, controller, out, force=force, progress=lambda name: typer.echo(f"  running {name}"))
    typer.echo((folder / "compare.md").read_text(), nl=False)
    typer.echo(f"report: {folder / 'report.html'}")


@app.command()
@_guard
def certify(
    target: str = typer.Argument(..., help="scenario file or built-in name (adaptive-sync, linear-consensus, "
                                           "resilient-consensus)"),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="folder for certificate.json and plots"),
    set_: Optional[list[str]] = SetOption,
    tau: float = typer.Option(0.15, "--tau", help="delay bound for the L2 gain and string stability [s]"),
    horizon: float = typer.Option(300.0, "--horizon", help="simulated horizon of the empirical margins [s]"),
    gains: str = typer.Option("initial", "--gains", help="initial, final (of a run) or box (initial..final)"),
    grouping: str = typer.Option("single", "--grouping",
                                 help="delays: single (one on every link), common (one per kind), per-link"),
    force: bool = typer.Option(False, "--force", help="replace an existing folder"),
):
    """Delay bounds side by side: seed theorems, reference LMI, empirical margins, string stability."""
    from .run.certify import certify_scenario, write_certificate
    from .scenario.load import load

    loaded = load(target, set_ or [])
    if tau <= 0:
        raise InputError("must be > 0", field="--tau")
    if horizon <= 0:
        raise InputError("must be > 0", field="--horizon")
    if out is not None:
        _check_out(out, force, "certificate.json", "certificate")  # before minutes of bisection, not after
    result = certify_scenario(loaded, tau, horizon, gains, grouping, say=typer.echo)
    for finding in result["findings"]:
        typer.echo(f"  FINDING: {finding}", err=True)
    if out is not None:
        folder = write_certificate(result, out, force=force)
        typer.echo(f"  written: {folder / 'certificate.json'}")


@app.command()
@_guard
def validate(
    target: str = typer.Argument(..., help="scenario file or built-in name"),
    set_: Optional[list[str]] = SetOption,
):
    """Check a scenario (schema, links, data files) without running it."""
    from .scenario.build import build_model
    from .scenario.load import load

    loaded = load(target, set_ or [])
    if getattr(loaded.scenario, "kind", "platoon") == "junction":
        from .junction.build import check_junction

        check_junction(loaded)
    else:
        build_model(loaded)
    typer.echo(f"{loaded.source}: ok ({loaded.scenario.name})")


@app.command("list")
@_guard
def list_():
    """List the built-in scenarios with a one-line description."""
    from .scenario.load import library_names, load

    names = library_names()
    width = max(len(n) for n in names)
    for name in names:
        typer.echo(f"{name:<{width}}  {load(name).scenario.description}")


@app.command()
@_guard
def show(name: str = typer.Argument(..., help="built-in scenario name")):
    """Print a built-in scenario, to start a new one from."""
    from .scenario.load import library_text

    typer.echo(library_text(name), nl=False)


@app.command()
@_guard
def schema(out: Optional[Path] = typer.Option(None, "--out", "-o", help="write to a file instead of stdout"),
           kind: str = typer.Option("platoon", "--kind", help="platoon or junction scenarios")):
    """Export the scenario JSON Schema (for editors)."""
    from .scenario.schema import Scenario

    if kind not in ("platoon", "junction"):
        raise InputError(f"unknown kind {kind!r}; expected platoon or junction", field="--kind")
    if kind == "junction":
        from .junction.schema import JunctionScenario as Scenario  # noqa: N814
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
def report(run_dir: Path = typer.Argument(..., help="a run folder written by `platoonlab run`")):
    """Re-render the plots and report.html of a run folder."""
    for name in ("manifest.json", "metrics.json", "timeseries.parquet"):
        if not (run_dir / name).is_file():
            raise InputError(f"not a run folder: {name} is missing", source=str(run_dir))
    from .report.html import write_report

    path = write_report(run_dir)
    typer.echo(f"report: {path}")


def main() -> None:
    app()


if __name__ == "__main__":
    sys.exit(main())
