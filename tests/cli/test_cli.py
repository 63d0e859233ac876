"""The command-line contract: list / show / schema / validate / run / report, exit codes
(0 ok, 2 bad input, 1 internal fault) and the run folder."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from platoonlab.cli import app
from platoonlab.scenario.load import library_names, library_text, load

runner = CliRunner()
BUILTIN = "lpf-trapezoid"
SHORT = ["--set", "simulation.duration=2"]
DATA_FILES = ("scenario.toml", "manifest.json", "metrics.json", "timeseries.parquet", "links.parquet")


def cli(*args: str):
    result = runner.invoke(app, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result


def ok(*args: str):
    result = cli(*args)
    assert result.exit_code == 0, f"exit {result.exit_code}: {result.stderr}"
    assert "Traceback" not in result.output
    return result


def one_error_line(result, code: int = 2) -> str:
    assert result.exit_code == code, f"exit {result.exit_code}: {result.stderr!r}"
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].strip(), f"not one line: {result.stderr!r}"
    assert "Traceback" not in result.output
    return lines[0]


def nan_as_null(table: pa.Table) -> pa.Table:
    """Arrow's ``equals`` finds NaN != NaN (the leader's spacing_error and gap are NaN), so
    compare with NaN turned into null, which ``equals`` matches."""
    columns = [pc.if_else(pc.is_nan(col), pa.scalar(None, col.type), col) if pa.types.is_floating(col.type) else col
               for col in table.columns]
    return pa.Table.from_arrays(columns, schema=table.schema)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def no_leftovers(parent: Path, keep: set[str] = frozenset()) -> None:
    if parent.exists():
        extra = {p.name for p in parent.iterdir()} - set(keep)
        assert not extra, f"left behind: {extra}"


@pytest.fixture
def tmp(tmp_path: Path) -> Path:
    return tmp_path.resolve()


@pytest.fixture(autouse=True)
def _no_debug(monkeypatch):
    monkeypatch.delenv("PLATOONLAB_DEBUG", raising=False)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    """One short run of the built-in (no report), shared by read-only tests."""
    out = tmp_path_factory.mktemp("shared").resolve() / "run"
    ok("run", BUILTIN, "--out", str(out), "--no-report", *SHORT)
    return out


# --------------------------------------------------------------------------- list / show / schema
def test_list_shows_every_builtin_with_its_description():
    from importlib import resources

    files = sorted(p.name[:-5] for p in resources.files("platoonlab.scenario").joinpath("library").iterdir()
                   if p.name.endswith(".toml"))
    assert files and library_names() == files
    lines = ok("list").stdout.splitlines()
    assert len(lines) == len(files)
    for name, line in zip(files, lines):
        listed, kind, description = line.split(maxsplit=2)
        assert listed == name
        assert kind == load(name).scenario.kind
        assert description.strip(), f"{name} has no description"
        assert description.strip() == load(name).scenario.description


@pytest.mark.parametrize("name", library_names())
def test_show_prints_toml_that_validates(name: str, tmp: Path):
    text = ok("show", name).stdout
    assert text == library_text(name)
    tomllib.loads(text)
    path = tmp / f"{name}.toml"
    path.write_text(text)
    result = ok("validate", str(path))
    assert f"{path}: ok" in result.stdout


def _schema_errors(instance, schema, root, path="scenario") -> list[str]:
    """A small JSON-Schema check of what pydantic emits ($ref, oneOf/anyOf, properties ...)."""
    if "$ref" in schema:
        ref = schema["$ref"].removeprefix("#/").split("/")
        target = root
        for part in ref:
            target = target[part]
        return _schema_errors(instance, target, root, path)
    for key in ("oneOf", "anyOf"):
        if key in schema:
            options = schema[key]
            if "discriminator" in schema and isinstance(instance, dict):
                tag = instance.get(schema["discriminator"]["propertyName"])
                mapping = schema["discriminator"]["mapping"]
                if tag not in mapping:
                    return [f"{path}: unknown tag {tag!r}"]
                options = [{"$ref": mapping[tag]}]
            results = [_schema_errors(instance, option, root, path) for option in options]
            if not any(not errs for errs in results):
                return [f"{path}: matches no option of {key}: {results}"]
            return []
    errors = []
    types = schema.get("type")
    if types is not None:
        checks = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None),
                  "integer": int, "number": (int, float)}
        allowed = types if isinstance(types, list) else [types]
        if not any(isinstance(instance, checks[t]) and not (t in ("integer", "number") and isinstance(instance, bool))
                   for t in allowed):
            return [f"{path}: {instance!r} is not of type {types}"]
    if "const" in schema and instance != schema["const"]:
        errors.append(f"{path}: {instance!r} != {schema['const']!r}")
    if "enum" in schema and instance not in schema["enum"]:
        errors.append(f"{path}: {instance!r} not in {schema['enum']}")
    if isinstance(instance, (int, float)) and not isinstance(instance, bool):
        if "minimum" in schema and instance < schema["minimum"]:
            errors.append(f"{path}: below minimum")
        if "exclusiveMinimum" in schema and instance <= schema["exclusiveMinimum"]:
            errors.append(f"{path}: not above exclusiveMinimum")
        if "maximum" in schema and instance > schema["maximum"]:
            errors.append(f"{path}: above maximum")
    if isinstance(instance, list):
        if len(instance) < schema.get("minItems", 0) or len(instance) > schema.get("maxItems", len(instance)):
            errors.append(f"{path}: wrong number of items")
        if "items" in schema:
            for i, item in enumerate(instance):
                errors += _schema_errors(item, schema["items"], root, f"{path}[{i}]")
    if isinstance(instance, dict):
        properties = schema.get("properties", {})
        for key in schema.get("required", []):
            if key not in instance:
                errors.append(f"{path}.{key}: required")
        for key, value in instance.items():
            if key in properties:
                errors += _schema_errors(value, properties[key], root, f"{path}.{key}")
            elif schema.get("additionalProperties") is False:
                errors.append(f"{path}.{key}: not in the schema")
    return errors


def test_schema_is_json_and_accepts_every_builtin(tmp: Path):
    text = ok("schema").stdout
    schema = json.loads(text)
    assert "schema_version" in schema["properties"]
    assert "schema_version" in schema["required"]
    assert schema.get("additionalProperties") is False
    kinds = {kind: json.loads(ok("schema", "--kind", kind).stdout) for kind in ("junction", "manoeuvre")}
    for name in library_names():
        data = tomllib.loads(library_text(name))
        which = kinds.get(data.get("kind"), schema)
        assert set(data) <= set(which["properties"]), name
        assert _schema_errors(data, which, which) == [], name
    # the checker itself refuses what the scenario loader refuses
    bad = tomllib.loads(library_text(BUILTIN))
    bad["simulation"]["speed"] = 1.0
    bad["leader"]["type"] = "warp"
    assert len(_schema_errors(bad, schema, schema)) == 2
    # --out writes the same text
    out = tmp / "schema.json"
    ok("schema", "--out", str(out))
    assert out.read_text() == text


# --------------------------------------------------------------------------- validate
def test_validate_builtin_by_name():
    result = ok("validate", BUILTIN, *SHORT)
    assert f"builtin:{BUILTIN}: ok" in result.stdout
    assert result.stderr == ""


# --------------------------------------------------------------------------- run
def test_run_writes_the_data_files(short_run: Path):
    for name in DATA_FILES:
        assert (short_run / name).is_file(), name
    manifest = json.loads((short_run / "manifest.json").read_text())
    assert manifest["scenario_name"] == BUILTIN
    assert manifest["duration"] == pytest.approx(2.0)
    assert manifest["engine"] == "compiled"  # which implementation of the tick ran
    metrics = json.loads((short_run / "metrics.json").read_text())
    assert "overall" in metrics
    resolved = tomllib.loads((short_run / "scenario.toml").read_text())
    assert resolved["simulation"]["duration"] == 2.0
    table = pq.read_table(short_run / "timeseries.parquet")
    assert set(table.column("run").to_pylist()) == {0}
    assert table.num_rows == 201 * 8  # 2 s at 0.01 s, both ends, 8 vehicles
    no_leftovers(short_run.parent, {short_run.name})


def test_run_writes_the_complete_folder_with_report(tmp: Path):
    out = tmp / "run"
    result = cli("run", BUILTIN, "--out", str(out), *SHORT)
    assert result.exit_code == 0, f"exit {result.exit_code}: {result.stderr}"
    assert "Traceback" not in result.output
    for name in (*DATA_FILES, "report.html"):
        assert (out / name).is_file(), name
    figures = json.loads((out / "plots" / "figures.json").read_text())["figures"]
    page = (out / "report.html").read_text()
    assert figures and all(f'id="fig-{f["name"]}"' in page for f in figures)  # the page draws them
    assert '<canvas class="scene"' in page and (out / "plots" / "animation.json").is_file()
    assert str(out) in result.stdout
    # piped, one line on stderr for each phase that took a second or more, with its duration
    assert re.fullmatch(r"(\S[^\n]* \.\.\. \d+\.\d s\n)*", result.stderr), result.stderr
    phases = [f"simulating {BUILTIN} (1 run)", "writing the run folder", "drawing plots and report.html"]
    said = [line.split(" ... ")[0] for line in result.stderr.splitlines()]
    assert said == [p for p in phases if p in said]  # known phases, in their order
    no_leftovers(tmp, {"run"})


def test_run_summary_on_stdout(short_run: Path, tmp: Path):
    result = ok("run", BUILTIN, "--out", str(tmp / "r"), "--no-report", *SHORT)
    said = [line.split(" ... ")[0] for line in result.stderr.splitlines()]  # the long phases, nothing else
    assert said == [p for p in (f"simulating {BUILTIN} (1 run)", "writing the run folder") if p in said]
    assert f"{BUILTIN}: simulated 1 x 200 steps" in result.stdout
    assert "results:" in result.stdout and "report:" not in result.stdout


@pytest.mark.parametrize("name", [BUILTIN, "lpf-trapezoid-bernoulli"])
def test_resolved_scenario_reruns_to_identical_results(name: str, tmp: Path):
    first, second = tmp / "first", tmp / "second"
    ok("run", name, "--out", str(first), "--no-report", *SHORT, "--set", "runs=2")
    ok("run", str(first / "scenario.toml"), "--out", str(second), "--no-report")
    for table in ("timeseries.parquet", "links.parquet"):
        a, b = pq.read_table(first / table), pq.read_table(second / table)
        assert a.num_rows > 0
        assert a.schema.equals(b.schema)
        assert nan_as_null(a).equals(nan_as_null(b)), table
    assert (first / "scenario.toml").read_text() == (second / "scenario.toml").read_text()
    assert json.loads((first / "metrics.json").read_text()) == json.loads((second / "metrics.json").read_text())
    m1, m2 = (json.loads((d / "manifest.json").read_text()) for d in (first, second))
    assert m1["scenario_sha256"] == m2["scenario_sha256"]
    assert m2["source"] == str(first / "scenario.toml")
    # the comparison can see a difference: another seed gives other numbers (latencies, losses)
    third = tmp / "third"
    ok("run", str(first / "scenario.toml"), "--out", str(third), "--no-report", "--set", "seed=12345")
    a, c = pq.read_table(first / "links.parquet"), pq.read_table(third / "links.parquet")
    assert not nan_as_null(a).equals(nan_as_null(c))


def test_runs_3_gives_three_runs(tmp: Path):
    out = tmp / "mc"
    ok("run", BUILTIN, "--out", str(out), "--no-report", *SHORT, "--set", "runs=3")
    table = pq.read_table(out / "timeseries.parquet")
    runs = table.column("run").to_pylist()
    assert sorted(set(runs)) == [0, 1, 2]
    assert table.num_rows == 3 * 201 * 8
    assert json.loads((out / "manifest.json").read_text())["runs"] == 3
    assert set(pq.read_table(out / "links.parquet").column("run").to_pylist()) == {0, 1, 2}


def test_existing_out_without_force_is_refused_and_untouched(short_run: Path):
    before = snapshot(short_run)
    mtimes = {p: p.stat().st_mtime_ns for p in short_run.rglob("*")}
    line = one_error_line(cli("run", BUILTIN, "--out", str(short_run), "--no-report", *SHORT))
    assert str(short_run) in line and "--out" in line and "--force" in line
    assert snapshot(short_run) == before
    assert {p: p.stat().st_mtime_ns for p in short_run.rglob("*")} == mtimes
    no_leftovers(short_run.parent, {short_run.name})


def test_existing_non_run_folder_without_force_is_untouched(tmp: Path):
    out = tmp / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me\n")
    one_error_line(cli("run", BUILTIN, "--out", str(out), "--no-report", *SHORT))
    assert snapshot(out) == {"notes.txt": b"keep me\n"}
    no_leftovers(tmp, {"mine"})


def test_force_replaces_a_run_folder(tmp: Path):
    out = tmp / "run"
    ok("run", BUILTIN, "--out", str(out), "--no-report", *SHORT)
    ok("run", BUILTIN, "--out", str(out), "--no-report", "--force", "--set", "simulation.duration=1")
    assert json.loads((out / "manifest.json").read_text())["duration"] == pytest.approx(1.0)
    no_leftovers(tmp, {"run"})


def test_force_never_deletes_a_file_platoonlab_did_not_write(tmp: Path):
    out = tmp / "run"
    ok("run", BUILTIN, "--out", str(out), "--no-report", *SHORT)
    (out / "plots").mkdir(exist_ok=True)
    (out / "plots" / "my-figure.svg").write_text("mine\n")
    before = snapshot(out)
    line = one_error_line(cli("run", BUILTIN, "--out", str(out), "--no-report", "--force", *SHORT))
    assert "plots/my-figure.svg" in line and "did not write" in line and str(out) in line
    assert snapshot(out) == before
    no_leftovers(tmp, {"run"})


def test_force_on_an_empty_folder(tmp: Path):
    out = tmp / "empty"
    out.mkdir()
    ok("run", BUILTIN, "--out", str(out), "--no-report", "--force", *SHORT)
    assert (out / "manifest.json").is_file()


def test_default_out_is_runs_name_timestamp(tmp: Path, monkeypatch):
    monkeypatch.chdir(tmp)
    ok("run", BUILTIN, "--no-report", *SHORT)
    made = list((tmp / "runs").iterdir())
    assert len(made) == 1 and made[0].name.startswith(f"{BUILTIN}-")
    assert (made[0] / "manifest.json").is_file()


# --------------------------------------------------------------------------- report
def test_report_rerenders_a_run_folder(tmp: Path):
    out = tmp / "run"
    ok("run", BUILTIN, "--out", str(out), "--no-report", *SHORT)
    assert not (out / "report.html").exists()
    result = cli("report", str(out))
    assert result.exit_code == 0, f"exit {result.exit_code}: {result.stderr}"
    assert (out / "report.html").is_file() and (out / "plots" / "figures.json").is_file()
    first = (out / "report.html").stat().st_mtime_ns
    assert cli("report", str(out), "--static").exit_code == 0  # and again, over the existing report
    assert (out / "report.html").stat().st_mtime_ns >= first
    # --static: a PNG of every figure the page draws, linked from it, and the animation as a video
    names = [f["name"] for f in json.loads((out / "plots" / "figures.json").read_text())["figures"]
             if f.get("png")]
    page = (out / "report.html").read_text()
    for name in names:
        assert (out / "plots" / f"{name}.png").stat().st_size > 1000 and f'href="plots/{name}.png"' in page
    assert [p.name for p in (out / "plots").glob("animation.*") if p.suffix != ".json"]


@pytest.mark.parametrize("make", ["empty folder", "missing folder", "a file", "half a run"])
def test_report_on_a_non_run_folder(make: str, tmp: Path, short_run: Path):
    target = tmp / "x"
    if make == "empty folder":
        target.mkdir()
    elif make == "a file":
        target.write_text("hello\n")
    elif make == "half a run":
        target.mkdir()
        (target / "manifest.json").write_bytes((short_run / "manifest.json").read_bytes())
    line = one_error_line(cli("report", str(target)))
    assert str(target) in line and "not a run folder" in line
    if make == "empty folder":
        assert list(target.iterdir()) == []


# --------------------------------------------------------------------------- internal faults
def test_internal_fault_exits_1_with_one_line(tmp: Path, monkeypatch):
    import platoonlab.platoon.run as runner_module

    def boom(*args, **kwargs):
        raise RuntimeError("simulated fault")

    monkeypatch.setattr(runner_module, "execute_runs", boom)
    out = tmp / "run"
    line = one_error_line(cli("run", BUILTIN, "--out", str(out), "--no-report", *SHORT), code=1)
    assert line.startswith("internal error: RuntimeError: simulated fault")
    assert "PLATOONLAB_DEBUG" in line
    no_leftovers(tmp)


def test_fault_while_writing_leaves_no_folder(tmp: Path, monkeypatch):
    from platoonlab.run.sink import ParquetSink

    def boom(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(ParquetSink, "write", boom)
    out = tmp / "runs" / "run"
    line = one_error_line(cli("run", BUILTIN, "--out", str(out), "--no-report", *SHORT), code=1)
    assert "disk on fire" in line
    assert not out.exists()
    no_leftovers(out.parent)


def test_debug_env_shows_the_exception(monkeypatch, tmp: Path):
    import platoonlab.platoon.run as runner_module

    def boom(*args, **kwargs):
        raise RuntimeError("simulated fault")

    monkeypatch.setattr(runner_module, "execute_runs", boom)
    monkeypatch.setenv("PLATOONLAB_DEBUG", "1")
    result = runner.invoke(app, ["run", BUILTIN, "--out", str(tmp / "run"), "--no-report", *SHORT])
    assert isinstance(result.exception, RuntimeError)


# --------------------------------------------------------------------------- real processes
def _python(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PLATOONLAB_DEBUG"}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=60)


def test_subprocess_run_exits_0(tmp: Path):
    out = tmp / "run"
    proc = _python("-m", "platoonlab.cli", "run", BUILTIN, "--out", str(out), "--no-report", *SHORT, cwd=tmp)
    assert proc.returncode == 0, proc.stderr
    # the phases that took a second or more, alone (a short run may have none)
    assert re.fullmatch(r"(\S[^\n]* \.\.\. \d+\.\d s\n){0,2}", proc.stderr), proc.stderr
    for name in DATA_FILES:
        assert (out / name).is_file()


def test_subprocess_help_and_no_arguments(tmp: Path):
    proc = _python("-m", "platoonlab.cli", "--help", cwd=tmp)
    assert proc.returncode == 0 and "run" in proc.stdout and proc.stderr == ""
    proc = _python("-m", "platoonlab.cli", cwd=tmp)  # no command: the help, as a usage error
    assert proc.returncode == 2 and "Usage" in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr


def test_subprocess_internal_fault_exits_1_without_traceback(tmp: Path):
    code = ("import sys, platoonlab.platoon.run as r\n"
            "def boom(*a, **k): raise RuntimeError('simulated fault')\n"
            "r.execute_runs = boom\n"
            "from platoonlab.cli import main\n"
            "sys.argv = ['platoonlab', 'run', 'lpf-trapezoid', '--out', 'run', '--no-report']\n"
            "sys.exit(main())\n")
    proc = _python("-c", code, cwd=tmp)
    assert proc.returncode == 1
    assert proc.stderr.splitlines() == [
        "internal error: RuntimeError: simulated fault (set PLATOONLAB_DEBUG=1 for a traceback)"]
    assert "Traceback" not in proc.stdout + proc.stderr
    assert list(tmp.iterdir()) == []
