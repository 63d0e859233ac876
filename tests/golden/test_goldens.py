"""Every built-in scenario reproduces its golden numbers (tests/golden/builtins.json).

The goldens were recorded at the commit each names, where the numpy reference and the
compiled tick agreed to the last bit on every built-in: they are the oracle that holds the
engine to yesterday's numbers while its code moves (tests/golden/record.py says when to
re-record). Metrics and the sampled states must agree to 1e-12 (absolute plus relative).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.golden.fingerprint import GOLDEN_FILE, NUMPY_TARGETS_OFF, compare, overrides_for

HERE = Path(__file__).resolve().parent
GOLDENS = json.loads((HERE / GOLDEN_FILE).read_text())["scenarios"]
NAMES = sorted(GOLDENS)
SHARES = 2  # one subprocess per share: xdist's two workers take one each


def test_every_builtin_has_a_golden():
    from platoonlab.scenario.load import library_names

    assert sorted(library_names()) == NAMES
    for name in NAMES:  # the goldens ran what the built-in runs today (only fewer runs)
        assert GOLDENS[name]["overrides"] == overrides_for(name)


@pytest.mark.slow
@pytest.mark.parametrize("share", range(SHARES))
def test_builtins_reproduce_their_goldens(share):
    names = NAMES[share::SHARES]
    env = {**os.environ, **NUMPY_TARGETS_OFF}
    done = subprocess.run([sys.executable, str(HERE / "compute.py"), *names], capture_output=True, text=True,
                          env=env, cwd=HERE.parents[1])
    assert done.returncode == 0, done.stderr[-3000:]
    actual = json.loads(done.stdout)
    departures = []
    for name in names:
        expected = {k: v for k, v in GOLDENS[name].items() if k in ("metrics", "samples")}
        found = compare(expected, actual[name], name)
        departures += found[:5] + ([f"{name}: ... {len(found) - 5} more"] if len(found) > 5 else [])
    assert not departures, "\n".join(departures)
