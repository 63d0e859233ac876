"""The scenario-kind contract, checked over the registry: every built-in of every kind
validates, runs briefly to a complete run folder, re-renders its report from the files
alone to the same plot files, and every command either works or exits 2 with one line."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import platoonlab as pl
from platoonlab.cli import app
from platoonlab.kinds import COMMANDS, REGISTRY, get_kind, kind_names
from platoonlab.kinds.contract import Requirement
from platoonlab.scenario.header import ScenarioHeader
from platoonlab.scenario.load import library_names, load

runner = CliRunner()
SHORT = ["--set", "simulation.duration=2"]
#: Columns that mean the same thing in every kind's timeseries.parquet.
SHARED_COLUMNS = ("run", "time", "vehicle", "position", "speed", "control")
BUILTINS = {name: load(name).scenario.kind for name in library_names()}


def invoke(*args: str):
    result = runner.invoke(app, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result


def one_line_exit_2(result) -> str:
    assert result.exit_code == 2, f"exit {result.exit_code}: {result.output}"
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output, result.stderr
    return lines[0]


def digests(folder: Path) -> dict[str, str]:
    """Every file of the folder but report.html (it holds nothing random, but is rewritten)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != "report.html"}


def test_every_kind_is_registered_with_a_schema_on_the_shared_header():
    assert set(kind_names()) == set(REGISTRY) and "platoon" in REGISTRY and "junction" in REGISTRY
    for name in kind_names():
        kind = get_kind(name)
        assert kind.name == name and kind.summary
        assert issubclass(kind.schema, ScenarioHeader)
        assert {"run", "validate", "report"} <= kind.commands <= set(COMMANDS)
        assert kind.required_files


def test_every_kind_has_built_ins():
    assert set(BUILTINS.values()) == set(kind_names())


@pytest.mark.parametrize("name", sorted(BUILTINS))
def test_builtin_validates_runs_and_rerenders_from_its_files(name: str, tmp_path: Path):
    kind = BUILTINS[name]
    assert invoke("validate", name).exit_code == 0
    out = tmp_path / "run"
    result = invoke("run", name, "--out", str(out), *SHORT)
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == kind and manifest["scenario_name"] == name and manifest["duration"] == 2.0
    for field in ("seed", "runs", "dt", "record_period", "scenario_sha256", "platoonlab_version", "source"):
        assert field in manifest, field
    for required in ("scenario.toml", "metrics.json", "report.html", *get_kind(kind).required_files):
        assert (out / required).is_file(), required
    table = pq.read_schema(out / "timeseries.parquet")
    assert set(SHARED_COLUMNS) <= set(table.names), table.names
    plots = sorted(p.name for p in (out / "plots").iterdir())
    assert plots, "no plots"
    page = (out / "report.html").read_text()
    # every figure is on the page (plots/.platoonlab: the list of what platoonlab drew there)
    assert all(f"plots/{p}" in page for p in plots if not p.endswith(".tmp") and p != ".platoonlab")
    before = digests(out)
    assert invoke("report", str(out)).exit_code == 0
    assert digests(out) == before  # the same plot files, byte for byte, from the files alone


@pytest.mark.parametrize("kind", kind_names())
@pytest.mark.parametrize("command", [c for c in COMMANDS if c not in ("run", "validate", "report")])
def test_a_command_a_kind_does_not_support_exits_2_saying_so(kind: str, command: str, tmp_path: Path):
    name = next(n for n, k in sorted(BUILTINS.items()) if k == kind)
    args = {"compare": ["compare", name, "-c", "cacc"], "certify": ["certify", name]}[command]
    if get_kind(kind).supports(command):
        pytest.skip(f"{kind} supports {command}: tests/cli/test_{command}.py runs it")
    line = one_line_exit_2(invoke(*args, "--out", str(tmp_path / "x")))
    assert f"does not support {kind}" in line and "kind" in line
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("kind", kind_names())
def test_run_certify_on_a_kind_without_certificates_exits_2_before_running(kind: str, tmp_path: Path):
    if get_kind(kind).supports("certify"):
        pytest.skip("covered by tests/cli/test_run_certify.py")
    name = next(n for n, k in sorted(BUILTINS.items()) if k == kind)
    line = one_line_exit_2(invoke("run", name, "--certify", "--out", str(tmp_path / "x"), *SHORT))
    assert "certify" in line
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("kind", kind_names())
def test_report_refuses_a_folder_missing_a_file_its_kind_needs(kind: str, tmp_path: Path):
    name = next(n for n, k in sorted(BUILTINS.items()) if k == kind)
    out = tmp_path / "run"
    assert invoke("run", name, "--out", str(out), "--no-report", *SHORT).exit_code == 0
    missing = get_kind(kind).required_files[-1]
    (out / missing).unlink()
    line = one_line_exit_2(invoke("report", str(out)))
    assert missing in line and str(out) in line


def test_schema_of_every_kind_and_an_unknown_kind():
    for kind in kind_names():
        result = invoke("schema", "--kind", kind)
        assert result.exit_code == 0
        assert json.loads(result.stdout)["properties"]["kind"]
    line = one_line_exit_2(invoke("schema", "--kind", "boat"))
    assert "--kind" in line and "platoon" in line


def test_an_unknown_kind_in_a_file_names_the_field(tmp_path: Path):
    path = tmp_path / "s.toml"
    path.write_text('schema_version = 1\nkind = "boat"\nname = "x"\n')
    line = one_line_exit_2(invoke("validate", str(path)))
    assert str(path) in line and "kind" in line and "boat" in line


@pytest.mark.parametrize("kind", kind_names())
def test_the_shared_header_means_the_same_for_every_kind(kind: str):
    name = next(n for n, k in sorted(BUILTINS.items()) if k == kind)
    sc = load(name, ["simulation.duration=3", "seed=7"]).scenario
    assert sc.simulation.duration == 3 and sc.seed == 7 and sc.runs >= 1
    for bad, field in (("runs=true", "runs"), ("seed=-1", "seed"), ('name="../x"', "name"),
                       ('name=".hidden"', "name"), ('name="a/b"', "name")):
        with pytest.raises(pl.InputError) as err:
            load(name, [bad])
        assert err.value.field == field, (bad, err.value)


def test_the_library_api_covers_every_kind():
    for kind in kind_names():
        name = next(n for n, k in sorted(BUILTINS.items()) if k == kind)
        loaded = pl.load(name, ["simulation.duration=2"])
        assert pl.build_model(loaded) is not None
        execution = pl.execute(loaded)
        assert execution.metrics and execution.summary and execution.elapsed > 0
        assert set(SHARED_COLUMNS) <= set(execution.tables["timeseries"].column_names)


MISSING = {
    "sumo": (["run", "cacc-sinusoid", "--set", "backend.type=sumo"], "libsumo", "backend.type", "sumo"),
    "certify": (["certify", "lpf-trapezoid"], "cvxpy", "certify", "lmi"),
    "run --certify": (["run", "lpf-trapezoid", "--certify"], "cvxpy", "certify", "lmi"),
    "dmpc": (["run", "dmpc-paper"], "daqp", "controller.solver", "mpc"),
    "validate dmpc": (["validate", "dmpc-paper"], "daqp", "controller.solver", "mpc"),
    "validate sumo": (["validate", "cacc-sinusoid", "--set", "backend.type=sumo"], "libsumo", "backend.type",
                      "sumo"),
}


@pytest.mark.parametrize("case", sorted(MISSING))
def test_a_missing_optional_package_exits_2_with_the_pip_command_before_any_work(case, tmp_path, monkeypatch):
    args, module, field, extra = MISSING[case]
    real = Requirement.missing
    monkeypatch.setattr(Requirement, "missing", lambda self: self.module == module or real(self))
    import platoonlab.platoon.run as runner

    def no_work(*a, **k):
        raise AssertionError("simulated before checking the requirements")

    monkeypatch.setattr(runner, "execute_runs", no_work)
    out = tmp_path / "x"
    extra_args = ["--out", str(out)] if args[0] in ("run", "certify") else []
    line = one_line_exit_2(invoke(*args, *extra_args))
    assert field in line and module in line
    from platoonlab.core.extras import install_command

    assert install_command(extra) in line  # tests/unit/test_extras.py: the command for this environment
    assert not out.exists()
