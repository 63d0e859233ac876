"""A seeded generator of hostile command lines: case ``i`` is the same on every machine.

Each case starts from a built-in scenario of one kind (platoon, DMPC platoon, junction, manoeuvre),
shortened so that a run takes a fraction of a second, mutates 1-4 of its fields (types,
signs, magnitudes, NaN/inf, huge and deeply nested values, unknown keys, deleted keys),
hands it over as a file or as ``--set`` values, and picks a command (run, sweep, certify,
compare, validate, and a few others) with good and bad option strings.

The cost of a case is bounded by the job's own sanity bound (tests lower
PLATOONLAB_MAX_WORK): a mutation that makes a job huge is refused up front, which is what
the property test checks.
"""

from __future__ import annotations

import copy
import json
import math
import random
import tomllib
from dataclasses import dataclass, field

from platoonlab.scenario.load import library_text

#: kind -> built-in scenarios mutated (every kind of scenario the library has, each family once).
BASES = {
    "platoon": ["lpf-trapezoid", "cacc-sinusoid-lossy", "resilient-dos-v3-lpf", "pf-wltc",
                "lpf-trapezoid-prescribed", "lpf-trapezoid-gilbert-elliott", "resilient-burst-br",
                "lpf-disturbance", "acc-sinusoid", "ploeg-sinusoid", "resilient-spoofing-v3-lpf",
                "resilient-falsification-v4-br", "resilient-manoeuvre-replay-v3-br", "cacc-braking-lossy",
                "cacc-sinusoid-80211p"],
    "dmpc": ["dmpc-paper", "dmpc-turtlebot", "dmpc-beacons-falsification"],
    "junction": ["junction-seed-5g", "junction-random", "junction-falsification-v1", "junction-seed-uncoordinated"],
    "manoeuvre": ["join-back", "join-middle-lossy", "leave-middle", "split"],
}
#: [s] a duration short enough for the property test (a junction needs time to cross).
SHORT = {"platoon": 3.0, "dmpc": 2.0, "junction": 25.0, "manoeuvre": 8.0}
#: Axes a sweep varies (some of them meaningless for the kind: refused with exit 2).
AXES = {
    "platoon": ["network.period", "platoon.lag", "controller.gains", "seed", "network.loss.p", "platoon.u_max",
                "leader.v_cruise", "spacing.distance", "simulation.dt"],
    "dmpc": ["controller.eps", "controller.horizon", "platoon.u_max", "controller.weights.Q", "network.delay.interval"],
    "junction": ["network.period", "network.loss.p", "vehicles.0.distance", "junction.ca_size", "control.type"],
    "manoeuvre": ["network.loss", "platoon.speed", "platoon.vehicles", "seed", "manoeuvres.0.at", "simulation.dt"],
}
#: The share of benign cases: most hostile cases are refused (exit 2), and the checks of a
#: result (finite, meaningful metrics) need cases that run.
BENIGN = 0.15
CONTROLLERS = ["acc", "cacc", "ploeg", "flatbed", "consensus", "scenario", "dmpc", "", "CACC", "x" * 300]
METRICS = ["min_gap", "collisions", "spacing_error_max", "conflicts", "energy", "nonsense", ""]
WORDS = ["lpf", "pf", "br", "beacon", "prescribed", "bernoulli", "constant", "trapezoid", "adaptive-sync",
         "cacc", "resilient-consensus", "junction", "dmpc", "virtual-platoon", "none", "uniform", "S", "N",
         "left", "xc90", "../x", "a/b", ".hidden", "", " ", "\t", "é", "zoh", "euler", "numpy", "fast"]


@dataclass
class Case:
    index: int
    kind: str  # platoon, dmpc, junction, manoeuvre
    base: str  # the built-in scenario mutated
    command: str
    argv: list[str]  # {dir} stands for the case's folder
    files: dict[str, bytes] = field(default_factory=dict)  # written into {dir} before the call
    out: str | None = None  # the folder the command may write ({dir}/...), None if none
    mutations: list[str] = field(default_factory=list)  # what was changed, for the failure message
    benign: bool = False  # values nudged, options good: a case meant to run, whose results are checked


def _number(rng: random.Random, like: float | int | None = None):
    """A number near ``like`` or one chosen to hurt: signs, magnitudes, NaN and inf."""
    picks = [0, -1, 1, 0.0, -0.0, 1e-300, 5e-324, 1e300, -1e300, 1.7976931348623157e308, math.inf, -math.inf,
             math.nan, 2**53 + 1, 2**63, -(2**63), 10**20, 0.5, 7, 1e-9, 1e9, 3.0]
    if like is not None and not isinstance(like, bool) and abs(like) < 1e300:
        picks += [-like, like * 10.0 ** rng.randint(-12, 12), like + 1, like * 0.999,
                  int(like) if math.isfinite(like) else 0, float(like) * 2]
    return rng.choice(picks)


def _value(rng: random.Random, like=None, depth: int = 0):
    """A value of a random type, or a perturbation of ``like`` (the field's own value)."""
    roll = rng.random()
    if like is not None and roll < 0.45:
        if isinstance(like, bool):
            return rng.choice([not like, 1, 0, "true"])
        if isinstance(like, (int, float)):
            return _number(rng, like)
        if isinstance(like, str):
            return rng.choice(WORDS + [like.upper(), like + " ", like[:-1], like * 50])
        if isinstance(like, list):
            mutated = list(like)
            op = rng.randrange(5)
            if op == 0 and mutated:
                mutated.pop(rng.randrange(len(mutated)))
            elif op == 1:
                mutated.append(mutated[-1] if mutated else 1.0)
            elif op == 2 and mutated:
                i = rng.randrange(len(mutated))
                mutated[i] = _value(rng, mutated[i], depth + 1)
            elif op == 3:
                mutated = mutated * rng.choice([0, 10, 1000])
            else:
                mutated = mutated[::-1]
            return mutated
        if isinstance(like, dict) and like:
            mutated = dict(like)
            key = rng.choice(list(mutated))
            mutated[key] = _value(rng, mutated[key], depth + 1)
            return mutated
    if roll < 0.65:
        return _number(rng)
    if roll < 0.75:
        return rng.choice([True, False])
    if roll < 0.85:
        return rng.choice(WORDS + ["8", "0.01", "nan", "1e9"])
    if roll < 0.93 and depth < 3:
        return [_value(rng, None, depth + 1) for _ in range(rng.randint(0, 4))]
    if depth < 3:
        return {rng.choice(["type", "p", "low", "high", "x", "speed", "value"]): _value(rng, None, depth + 1)
                for _ in range(rng.randint(0, 3))}
    return rng.choice([0, "x", 1.5])


def _paths(node, prefix=()):
    """Every key path of a parsed scenario, tables, lists' items and leaves."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield prefix + (key,)
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            if isinstance(value, (dict, list)):
                yield from _paths(value, prefix + (i,))


def _get(data, path):
    node = data
    for key in path:
        node = node[key]
    return node


def _mutate(rng: random.Random, data: dict, done: list[str]) -> None:
    """One mutation of ``data`` in place, described in ``done``."""
    paths = list(_paths(data))
    if not paths:
        data["name"] = "emptied"
        paths = [("name",)]
    op = rng.random()
    if op < 0.6:  # a field's value
        path = rng.choice(paths)
        parent = _get(data, path[:-1])
        parent[path[-1]] = value = _value(rng, parent[path[-1]])
        done.append(f"{_dotted(path)}={value!r}"[:200])
    elif op < 0.72:  # a field removed
        path = rng.choice(paths)
        del _get(data, path[:-1])[path[-1]]
        done.append(f"del {_dotted(path)}")
    elif op < 0.84:  # an unknown key
        tables = [()] + [p for p in paths if isinstance(_get(data, p), dict)]
        path = rng.choice(tables)
        key = rng.choice(["colour", "Followers", "type ", "unknown", "runs", "x.y", "", "kind", "seed"])
        _get(data, path)[key] = _value(rng)
        done.append(f"add {_dotted(path + (key,))}")
    elif op < 0.92:  # a whole table replaced by a scalar or a list, or a scalar by a table
        path = rng.choice(paths)
        parent = _get(data, path[:-1])
        parent[path[-1]] = value = rng.choice([0, "x", [], {}, [1, 2], {"type": "none"}, [{"a": 1}]])
        done.append(f"{_dotted(path)}={value!r}")
    else:  # huge values
        path = rng.choice(paths)
        parent = _get(data, path[:-1])
        value = rng.choice([[1.0] * 100_000, "x" * 1_000_000, list(range(5000)), 10**400])
        parent[path[-1]] = value
        done.append(f"{_dotted(path)}=<huge {type(value).__name__}>")


def _nudge(rng: random.Random, data: dict, done: list[str]) -> None:
    """One number of ``data`` scaled by 0.5-2 (an integer stays an integer, >= 1 if it was)."""
    leaves = [p for p in _paths(data) if p[0] != "schema_version" and isinstance(_get(data, p), (int, float))
              and not isinstance(_get(data, p), bool)]
    if not leaves:
        return
    path = rng.choice(leaves)
    parent = _get(data, path[:-1])
    old, factor = parent[path[-1]], rng.choice([0.5, 0.8, 0.9, 1.1, 1.25, 2.0])
    new = max(int(round(old * factor)), min(old, 1)) if isinstance(old, int) else old * factor
    parent[path[-1]] = new
    done.append(f"{_dotted(path)}={new!r} (nudged)")


def _dotted(path) -> str:
    return ".".join(str(p) for p in path)


def toml_inline(value) -> str:
    """A value as a --set value (TOML inline)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # its escapes (\\n, \\", \\uXXXX) are TOML's
    if isinstance(value, list):
        return "[" + ", ".join(toml_inline(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f'"{k}" = {toml_inline(v)}' for k, v in value.items()) + "}"
    raise TypeError(type(value))


def toml_file(data: dict) -> str:
    """A scenario as a TOML document: each top-level key on its line, tables inline."""
    return "".join(f'"{k}" = {toml_inline(v)}\n' for k, v in data.items())


def _shortened(kind: str, base: str) -> dict:
    data = tomllib.loads(library_text(base))
    sim = data.setdefault("simulation", {})
    sim["duration"] = min(sim.get("duration", SHORT[kind]), SHORT[kind])
    data["runs"] = 1
    return data


def _changes(data, pristine, prefix=()) -> list[str]:
    """--set values that turn ``pristine`` into ``data`` (a deleted key stays: --set cannot delete)."""
    sets = []
    for key, value in data.items():
        path = prefix + (key,)
        old = pristine.get(key, KeyError) if isinstance(pristine, dict) else KeyError
        if isinstance(value, dict) and isinstance(old, dict):
            sets += _changes(value, old, path)
        elif old is KeyError or type(old) is not type(value) or old != value:
            sets += ["--set", f"{_dotted(path)}={toml_inline(value)}"]
    return sets


def _scenario(rng: random.Random, case: Case, kind: str) -> tuple[str, list[str]]:
    """The scenario argument and its --set values: the mutated scenario as a file, or the
    built-in's name with the mutations as --set values (or both kinds of breakage)."""
    data = _shortened(kind, case.base)
    pristine = copy.deepcopy(data)
    if case.benign:  # 1-2 numbers nudged: a scenario that should run, and mean something
        for _ in range(rng.randint(1, 2)):
            _nudge(rng, data, case.mutations)
        count = None
    elif rng.random() < 0.08:  # an unmutated scenario: the command's options alone are tested
        count = 0
    else:
        count = rng.randint(1, 4)
    for _ in range(count or 0):
        _mutate(rng, data, case.mutations)
    sets: list[str] = []
    roll = rng.random()
    if roll < 0.55:
        text = toml_file(data).encode()
        breakage = 1.0 if case.benign else rng.random()
        if breakage < 0.03:
            text = text[: rng.randrange(max(1, len(text)))]
            case.mutations.append("truncated file")
        elif breakage < 0.05:
            text = b"\xff\xfe" + text
            case.mutations.append("not UTF-8")
        elif breakage < 0.07:
            text += b"deep = " + b"[" * 5000 + b"]" * 5000 + b"\n"
            case.mutations.append("nested 5000 deep")
        elif breakage < 0.08:
            text = b""
            case.mutations.append("empty file")
        case.files["s.toml"] = text
        target = "{dir}/s.toml"
    else:  # as --set values on the (shortened) built-in: its changed and new leaves
        target = case.base
        for key in ("simulation.duration", "runs"):
            sets += ["--set", f"{key}={toml_inline(_get(pristine, key.split('.')))}"]
        sets += _changes(data, pristine)
        if not case.benign and rng.random() < 0.1:
            sets += ["--set", rng.choice(["=", "noequals", "a..b=1", ".=2", "x=" + "[" * 5000,
                                          "runs=" + "9" * 400, "platoon.followers=\"8\"", "=1"])]
            case.mutations.append(f"--set {sets[-1][:40]}")
    if not case.benign and rng.random() < 0.01:
        target = rng.choice(["{dir}/missing.toml", "no-such-scenario", "", "{dir}", "../etc/passwd"])
        case.mutations.append(f"target {target}")
    return target, sets


def _out(rng: random.Random, case: Case) -> list[str]:
    """--out: a new folder mostly; else an existing file, a user's folder, odd names."""
    roll = 0.0 if case.benign else rng.random()
    if roll < 0.85:
        case.out = "{dir}/out"
    elif roll < 0.9:
        case.out = "{dir}/a/b/c/out"
    elif roll < 0.94:
        case.files["user/mine.txt"] = b"a user's file"
        case.out = "{dir}/user"
    elif roll < 0.97:
        case.files["afile"] = b"not a folder"
        case.out = "{dir}/afile"
    else:
        case.out = rng.choice(["{dir}/" + "x" * 300, "{dir}/out/..", "{dir}/ sp ace"])
    return ["--out", case.out]


def _pick(rng: random.Random, case: Case, good, bad, p_bad: float = 0.15):
    hostile = rng.random() < p_bad and not case.benign
    return rng.choice(bad) if hostile else rng.choice(good)


def _options(rng: random.Random, case: Case) -> list[str]:
    cmd = case.command
    if cmd == "run":
        opts = _out(rng, case)
        if rng.random() < 0.92:
            opts.append("--no-report")
        if rng.random() < 0.1:
            opts.append("--force")
        if rng.random() < 0.03:
            opts.append("--certify")
        return opts
    if cmd == "sweep":
        axes = AXES[case.kind]
        opts = _out(rng, case)
        for _ in range(rng.choice([0, 1, 1, 2])):
            axis = _pick(rng, case, axes, ["", "nope.key", "runs", "kind", "name"], 0.1)
            values = _pick(rng, case, ["0.1,0.2", "1,2", "0.5", "2,3,4", "[1.0, 4.0, 2.0],[1.0, 3.0, 2.0]"],
                           ["", ",", "nan,1", "inf", "-1,-2", "1e300", "\"a\",\"b\"", "1,,2", ",".join(["1"] * 500)],
                           0.25)
            opts += ["--vary", f"{axis}={values}"]
        if rng.random() < 0.2:
            opts.append("--zip")
        opts += ["--runs", _pick(rng, case, ["1", "2", "3"], ["0", "-1", "x", "1e9", "1000000000", "9" * 30, "2.5"])]
        jobs = _pick(rng, case, ["1"], ["0", "-3", "two", ""], 0.05)
        opts += ["--jobs", jobs]
        if rng.random() < 0.3:
            opts += ["--chunk", _pick(rng, case, ["1", "2", "100"], ["0", "-1", "1000000000000", "x"], 0.4)]
        if rng.random() < 0.2:
            opts += ["--timeseries", _pick(rng, case, ["0.5", "0.1"], ["nan", "inf", "-1", "0", "1e-9", "-inf", "x"], 0.6)]
        if rng.random() < 0.15:
            opts += ["--plot", rng.choice(METRICS)]
        if rng.random() < 0.05:
            opts.append("--resume")
        if rng.random() < 0.05:
            opts.append("--force")
        if rng.random() < 0.01:
            opts[opts.index("--jobs"):opts.index("--jobs") + 2] = ["--scheduler", rng.choice(
                ["garbage", "tcp://", "tcp://127.0.0.1:99999", "tcp://:1", "inproc://x"])]
        return opts
    if cmd == "certify":
        opts = _out(rng, case) if rng.random() < 0.7 else []
        opts += ["--horizon", _pick(rng, case, ["20", "30"], ["0", "-5", "nan", "inf", "1e300", "1e-300", "x"], 0.4)]
        if rng.random() < 0.4:
            opts += ["--tau", _pick(rng, case, ["0.15", "0.3"], ["0", "-1", "nan", "inf", "1e300", "1e-300"], 0.5)]
        if rng.random() < 0.3:
            opts += ["--gains", _pick(rng, case, ["initial", "final"], ["", "Initial", "x"], 0.5)]
        if rng.random() < 0.3:
            # common and per-link: refused at once above the LMI size limit (run/certify.py), as
            # on every 7-follower built-in; a platoon mutated smaller is certified within a minute
            opts += ["--grouping", _pick(rng, case, ["single", "common", "per-link"], ["", "all", "x", "Per-link"], 0.5)]
        if rng.random() < 0.1:
            opts.append("--printed")
        return opts
    if cmd == "compare":
        opts = _out(rng, case)
        for _ in range(rng.randint(0, 3)):
            opts += ["-c", _pick(rng, case, CONTROLLERS[:6], CONTROLLERS[6:], 0.3)]
        return opts
    return []


def case(index: int) -> Case:
    """Case ``index`` (the same on every machine: seeded by its index)."""
    rng = random.Random(f"platoonlab-property-{index}")
    kind = rng.choices(list(BASES), weights=[0.45, 0.17, 0.2, 0.18])[0]
    command = rng.choices(["run", "sweep", "validate", "certify", "compare", "other"],
                          weights=[0.47, 0.2, 0.15, 0.06, 0.04, 0.08])[0]
    c = Case(index, kind, rng.choice(BASES[kind]), command, [])
    # its own stream, so that the hostile cases stay what they were (the corpus names them)
    c.benign = command != "other" and random.Random(f"platoonlab-benign-{index}").random() < BENIGN
    if command == "other":
        c.argv = rng.choice([["show", rng.choice(["lpf-trapezoid", "nope", "", "../x"])],
                             ["schema", "--kind", rng.choice(["platoon", "junction", "dmpc", "x", ""])],
                             ["report", "{dir}"], ["report", "{dir}/missing"], ["list"], ["nope"], [],
                             ["run"], ["sweep", "lpf-trapezoid", "--vary"], ["--version"],
                             ["run", "lpf-trapezoid", "--no-such-option"], ["validate", "\udcff"]])
        return c
    target, sets = _scenario(rng, c, kind)
    c.argv = [command, target, *sets, *_options(rng, c)]
    if not c.benign and rng.random() < 0.03:  # an option string broken in place
        i = rng.randrange(len(c.argv))
        c.argv[i] = rng.choice(["--", "-", "--set", "--out", "--runs=", "\x00", "-x"])
        c.mutations.append(f"argv[{i}] broken")
        c.out = None  # where it writes, if anywhere, is the broken line's: e.g. --out - writes ./-
    return c


if __name__ == "__main__":  # python -m tests.property.generate 123: what case 123 runs
    import sys

    for arg in sys.argv[1:]:
        c = case(int(arg))
        print(f"case {c.index}: {c.kind} {c.base}: {c.mutations}\n  argv {[a[:120] for a in c.argv]}\n"
              f"  files {sorted(c.files)}")
