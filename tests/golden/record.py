"""Record the golden numbers of every built-in scenario (tests/golden/builtins.json).

The goldens are the oracle that replaced the second (numpy) engine: they were recorded
once, at the commit named in the file, when the numpy reference and the compiled tick
still agreed to the last bit on every built-in (tests/engine/ at that commit). A change
that moves a golden number must say why in its commit; re-record only then:

    python tests/golden/record.py            # every built-in
    python tests/golden/record.py NAME ...   # some of them (the others are kept)
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from tests.golden.fingerprint import GOLDEN_FILE, fingerprint, overrides_for  # noqa: E402


def main(names: list[str]) -> None:
    from platoonlab.scenario.load import library_names

    names = names or library_names()
    path = HERE / GOLDEN_FILE
    stored = json.loads(path.read_text()) if path.is_file() else {"scenarios": {}}
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=HERE).stdout.strip()
    for name in names:
        start = time.perf_counter()
        stored["scenarios"][name] = {"overrides": overrides_for(name), "recorded_at": commit,
                                     **fingerprint(name)}
        print(f"{name}: {time.perf_counter() - start:.2f} s", flush=True)
    stored["scenarios"] = dict(sorted(stored["scenarios"].items()))
    path.write_text(json.dumps(stored, indent=1, sort_keys=False) + "\n")


if __name__ == "__main__":
    import os

    from tests.golden.fingerprint import NUMPY_TARGETS_OFF

    if any(os.environ.get(k) != v for k, v in NUMPY_TARGETS_OFF.items()):  # numpy reads them at import
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, **NUMPY_TARGETS_OFF})
    main(sys.argv[1:])
