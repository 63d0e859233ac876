"""A campaign's processes keep freed memory for the next unit instead of giving it back."""

import subprocess
import sys

import pytest

PROBE = r"""
import sys
import numpy as np
from platoonlab.campaign.heap import keep_freed_memory

def rss_mb():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024

if sys.argv[1] == "keep":
    assert keep_freed_memory()
block = np.ones(50_000_000)  # 400 MB, touched
del block
print(rss_mb())
"""


def _rss_after_free(mode: str) -> float:
    done = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True)
    return float(done.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt and /proc")
def test_freed_blocks_stay_in_the_process_only_when_asked():
    assert _rss_after_free("default") < 300  # glibc gave the 400 MB back
    assert _rss_after_free("keep") > 400  # kept for the next unit
