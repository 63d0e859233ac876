"""Load scenario files: TOML -> overrides -> pydantic validation, with one-line errors."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ValidationError

from ..core.errors import InputError
from .schema import Scenario


@dataclass(frozen=True)
class LoadedScenario:
    scenario: Scenario
    source: str  # file path, or "builtin:NAME"
    base_dir: Path  # where relative data files are resolved


def library_names() -> list[str]:
    lib = resources.files("platoonlab.scenario").joinpath("library")
    return sorted(p.name[:-5] for p in lib.iterdir() if p.name.endswith(".toml"))


def library_text(name: str) -> str:
    lib = resources.files("platoonlab.scenario").joinpath("library")
    entry = lib.joinpath(f"{name}.toml")
    if not entry.is_file():
        raise InputError(f"no built-in scenario {name!r}; `platoonlab list` shows them", field="scenario")
    return entry.read_text()


def load(target: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> LoadedScenario:
    """Load a scenario file, or a built-in scenario by name, applying ``a.b=value`` overrides."""
    path = Path(target)
    if path.suffix == ".toml" or path.exists():
        source = str(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise InputError(f"cannot read scenario: {exc.strerror}", source=source) from None
        base_dir = path.resolve().parent
    else:
        source = f"builtin:{target}"
        text = library_text(str(target))
        base_dir = Path(".").resolve()
    data = parse_toml(text, source)
    for item in overrides:
        apply_override(data, item)
    return LoadedScenario(scenario=validate(data, source), source=source, base_dir=base_dir)


def parse_toml(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", source=source) from None


def validate(data: dict, source: str) -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = _field_path(data, err["loc"])
        message = err["msg"]
        if err["type"] == "extra_forbidden":
            message = "unknown key"
        elif err["type"] == "missing":
            message = "required field is missing"
        elif "input" in err and err["type"] not in ("value_error", "union_tag_invalid") and not isinstance(
                err["input"], (dict, list)):
            message = f"{message} (got {err['input']!r})"
        raise InputError(message, source=source, field=field) from None


def _field_path(data: Any, loc: tuple) -> str:
    """Dotted field path of a pydantic error, without the union tags pydantic inserts."""
    parts: list[str] = []
    node = data
    for item in loc:
        if isinstance(node, dict) and isinstance(item, str) and item not in node and node.get("type") == item:
            continue  # a discriminated-union tag, not a key of the file
        if isinstance(node, list) and isinstance(item, int):
            parts.append(f"[{item}]")
            node = node[item] if item < len(node) else None
            continue
        parts.append(str(item))
        node = node.get(item) if isinstance(node, dict) else None
    return ".".join(parts).replace(".[", "[") or "scenario"


def apply_override(data: dict, item: str) -> None:
    """Apply ``a.b.c=value``; the value is read as TOML (number, string, list ...) or a bare string."""
    if "=" not in item:
        raise InputError(f"override {item!r} is not of the form key=value", field="--set")
    key, raw = item.split("=", 1)
    key = key.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise InputError(f"override key {key!r} is empty or malformed", field="--set")
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _list_item(node, part, ".".join(parts[: depth + 1]))
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise InputError(f"{'.'.join(parts[:depth + 1])} is not a table", field=f"--set {key}")
    last = parts[-1]
    if isinstance(node, list):
        index = _list_index(node, last, key)
        node[index] = value
    else:
        node[last] = value


def _list_index(node: list, part: str, key: str) -> int:
    try:
        index = int(part)
    except ValueError:
        raise InputError(f"{key}: {part!r} must be a list index", field="--set") from None
    if not 0 <= index < len(node):
        raise InputError(f"{key}: index {index} out of range (list has {len(node)} items)", field="--set")
    return index


def _list_item(node: list, part: str, key: str):
    return node[_list_index(node, part, key)]


def dump(scenario: Scenario) -> str:
    """The resolved scenario as TOML (every default filled in)."""
    return tomli_w.dumps(scenario.model_dump(mode="json", exclude_none=True))
