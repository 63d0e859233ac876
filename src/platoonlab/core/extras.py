"""The exact command that installs an optional extra into the environment running platoonlab.

``pip install 'platoonlab[sumo]'`` works only where ``pip`` is the running environment's and
platoonlab comes from an index: after ``make demo`` it is neither (a checkout, installed
editable into ``.venv``). So the command names this interpreter (``python -m pip`` installs
into the environment that runs platoonlab), and for an editable install the checkout it came
from (PEP 610 ``direct_url.json``), relative to the working directory when inside it.
"""

from __future__ import annotations

import json
import os
import shlex
import sys
from functools import lru_cache
from pathlib import Path
from urllib.parse import unquote, urlparse


@lru_cache(maxsize=1)
def _editable_checkout() -> Path | None:
    """The folder platoonlab is installed editable from, or None (an ordinary install)."""
    from importlib import metadata

    try:
        text = metadata.distribution("platoonlab").read_text("direct_url.json")
    except metadata.PackageNotFoundError:
        return None
    if not text:
        return None
    try:
        info = json.loads(text)
    except ValueError:
        return None
    url = info.get("url", "")
    if not (info.get("dir_info") or {}).get("editable") or not url.startswith("file://"):
        return None
    return Path(unquote(urlparse(url).path))


def _short(path: Path) -> str:
    """``path`` relative to the working directory when inside it (``.venv/bin/python``)."""
    try:
        rel = os.path.relpath(path)
    except ValueError:  # another drive
        return str(path)
    return rel if not rel.startswith("..") else str(path)


def install_command(extra: str) -> str:
    """The shell command that installs ``platoonlab[extra]`` into this environment."""
    python = _short(Path(sys.executable))
    checkout = _editable_checkout()
    if checkout is not None:
        where = _short(checkout)
        target = f"{'.' if where == '.' else where}[{extra}]"
        return f"{shlex.quote(python)} -m pip install -e {shlex.quote(target)}"
    return f"{shlex.quote(python)} -m pip install {shlex.quote(f'platoonlab[{extra}]')}"
