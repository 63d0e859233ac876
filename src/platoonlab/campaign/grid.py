"""The parameter grid of a campaign: axes (a scenario key and its values), combined as a
full grid (every combination, the default) or zipped (the i-th value of every axis).

On the command line an axis is ``--vary KEY=V1,V2,...``: each value is read as in ``--set``
(a TOML value: number, string, list, inline table; a bare word is a string), values split
at the commas outside brackets, braces and quotes, so that
``--vary 'network.loss={type="bernoulli",p=0.1},{type="bernoulli",p=0.3}'`` has two values.
In a scenario file the same axes are the ``[sweep]`` table (:class:`SweepTable`).
"""

from __future__ import annotations

import itertools
import json
import tomllib
from dataclasses import dataclass
from typing import Any

from ..core.errors import InputError

#: Keys a campaign sets itself: varying them would change what a point means.
RESERVED = {"runs": "the number of runs per point is --runs", "seed": "each point's seed is derived from the seed",
            "kind": "a campaign has one kind", "sweep": "the sweep table is not a scenario key",
            "schema_version": "one schema version per campaign"}


@dataclass(frozen=True)
class Axis:
    key: str  # dotted scenario key, e.g. "network.loss.p"
    values: tuple  # TOML-typed values (float, int, str, list, dict ...)

    def labels(self) -> list[str]:
        return [label(v) for v in self.values]


def label(value: Any) -> str:
    """A short, stable text for a value: 0.1, cacc, {p=0.1, type=bernoulli}."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}={label(v)}" for k, v in sorted(value.items())) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(label(v) for v in value) + "]"
    return str(value)


def canonical(value: Any) -> str:
    """A value's identity (JSON, keys sorted): equal values give equal texts."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def split_values(text: str) -> list[str]:
    """``a,{b=1,c=2},[3,4],"x,y"`` -> four items: commas inside brackets or quotes are kept."""
    items, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote and text[i - 1] != "\\":
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return items


def parse_value(raw: str) -> Any:
    """As ``--set`` reads a value: TOML, else the bare text."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw.strip()


def parse_vary(item: str) -> Axis:
    """``KEY=V1,V2,...`` -> Axis; InputError naming ``--vary KEY`` for a malformed one."""
    if "=" not in item:
        raise InputError(f"{item!r} is not of the form KEY=V1,V2,...", field="--vary")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not p.strip() for p in key.split(".")):
        raise InputError(f"key {key!r} is empty or malformed (expected a.b.c=V1,V2,...)", field="--vary")
    if not raw.strip():
        raise InputError("no values (expected KEY=V1,V2,...)", field=f"--vary {key}")
    pieces = split_values(raw)
    if any(not p.strip() for p in pieces):
        raise InputError(f"an empty value in {raw!r}", field=f"--vary {key}")
    return make_axis(key, [parse_value(p) for p in pieces], f"--vary {key}")


def make_axis(key: str, values: list, field: str) -> Axis:
    """An axis checked on its own: a key a campaign may vary, at least one value, no repeats."""
    root = key.split(".")[0]
    if root in RESERVED:
        raise InputError(f"{key!r} cannot be varied: {RESERVED[root]}", field=field)
    if not isinstance(values, list) or not values:
        raise InputError("needs a non-empty list of values", field=field)
    seen = set()
    for v in values:
        c = canonical(v)
        if c in seen:
            raise InputError(f"the value {label(v)} appears twice", field=field)
        seen.add(c)
    return Axis(key, tuple(values))


def check_axes(axes: list[Axis], zipped: bool) -> None:
    keys = [a.key for a in axes]
    for i, key in enumerate(keys):
        if key in keys[:i]:
            raise InputError("the key is varied twice", field=f"--vary {key}")
        for j, other in enumerate(keys[:i]):  # a.b and a.b.c: the second overrides part of the first's values
            inside = key.startswith(other + ".")
            if inside and all(isinstance(v, dict) for v in axes[j].values):
                continue  # tables first, then a key set in each (a channel's type x its density)
            if inside or other.startswith(key + "."):
                raise InputError(f"overlaps --vary {other}" + (" (a key inside an axis of tables comes after it)"
                                                               if other.startswith(key + ".") else ""),
                                 field=f"--vary {key}")
    if zipped and len({len(a.values) for a in axes}) > 1:
        sizes = ", ".join(f"{a.key} has {len(a.values)}" for a in axes)
        raise InputError(f"zipped axes need the same number of values ({sizes})", field="--zip")


def points(axes: list[Axis], zipped: bool) -> list[dict[str, Any]]:
    """Every point of the grid, as {key: value}, in a fixed order (the first axis slowest)."""
    if not axes:
        return [{}]
    if zipped:
        combos = zip(*(a.values for a in axes))
    else:
        combos = itertools.product(*(a.values for a in axes))
    return [dict(zip((a.key for a in axes), combo)) for combo in combos]
