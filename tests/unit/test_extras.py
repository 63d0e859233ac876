"""The install command a missing extra's message prints: for this environment, runnable as is."""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

import platoonlab.core.extras as extras

CHECKOUT = Path(__file__).resolve().parents[2]


def test_an_editable_install_gets_pip_of_this_interpreter_on_its_checkout(monkeypatch):
    monkeypatch.chdir(CHECKOUT)
    assert extras._editable_checkout() == CHECKOUT  # make .venv/.test installs the checkout editable
    python = os.path.relpath(sys.executable)
    assert extras.install_command("sumo") == f"{shlex.quote(python)} -m pip install -e '.[sumo]'"
    monkeypatch.chdir(CHECKOUT.parent)
    assert extras.install_command("lmi").endswith(f" -m pip install -e '{CHECKOUT.name}[lmi]'")


def test_an_index_install_gets_the_package_name(monkeypatch, tmp_path):
    monkeypatch.setattr(extras, "_editable_checkout", lambda: None)
    monkeypatch.chdir(tmp_path)  # outside the environment: its interpreter named in full
    assert extras.install_command("report") == f"{shlex.quote(sys.executable)} -m pip install 'platoonlab[report]'"
