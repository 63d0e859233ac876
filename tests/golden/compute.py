"""Fingerprints of some built-ins, printed as JSON (run by the golden test in a subprocess
with numpy's AVX-512 targets off: fingerprint.NUMPY_TARGETS_OFF)."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.golden.fingerprint import fingerprint  # noqa: E402

if __name__ == "__main__":
    json.dump({name: fingerprint(name) for name in sys.argv[1:]}, sys.stdout)
