"""Load scenario files: TOML -> overrides -> pydantic validation, with one-line errors."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ValidationError

from ..core.errors import InputError


@dataclass(frozen=True)
class LoadedScenario:
    scenario: object  # the validated model of its kind (a ScenarioHeader subclass)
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
    data, source, base_dir = read_data(target, overrides)
    return LoadedScenario(scenario=validate(data, source), source=source, base_dir=base_dir)


def read_data(target: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> tuple[dict, str, Path]:
    """The parsed TOML of a scenario file or built-in with ``a.b=value`` overrides applied,
    before validation: (data, source, base_dir)."""
    path = Path(target)
    builtin = path.suffix != ".toml" and not path.is_file() and str(target) in library_names()
    if not builtin and (path.suffix == ".toml" or path.exists()):
        source = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot read scenario: {exc.strerror or exc}", source=source) from None
        except UnicodeDecodeError as exc:
            raise InputError(f"cannot read scenario: not UTF-8 text (byte {exc.start})", source=source) from None
        base_dir = path.resolve().parent
    else:
        source = f"builtin:{target}"
        text = library_text(str(target))
        base_dir = Path(".").resolve()
    data = parse_toml(text, source)
    for item in overrides:
        try:
            apply_override(data, item)
        except InputError as exc:
            raise exc.located(source=source) from None
    return data, source, base_dir


def parse_toml(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", source=source) from None
    except RecursionError:  # arrays or tables nested thousands deep: no scenario is
        raise InputError("malformed TOML: nested too deeply", source=source) from None


def validate(data: dict, source: str):
    """The validated scenario of the kind ``data`` names (``kind``, default platoon)."""
    from .kinds import DEFAULT_KIND, schema_of

    if not isinstance(data, dict):
        raise InputError("a scenario is a TOML table", source=source)
    model = schema_of(data.get("kind", DEFAULT_KIND), field="kind", source=source)
    try:
        scenario = model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        field = _field_path(data, errors[0]["loc"])
        err = errors[0]
        # A value that matches no member of a plain union gives one error per member; report
        # the one that got furthest into the value (e.g. lag[3] of a list, not "not a float").
        for other in errors[1:]:
            other_field = _field_path(data, other["loc"])
            if other_field.startswith((field + ".", field + "[")):
                err, field = other, other_field
        message = err["msg"]
        if err["type"] == "extra_forbidden":
            message = "unknown key"
        elif err["type"] == "missing":
            message = "required field is missing"
        elif err["type"] == "value_error":
            message = message.removeprefix("Value error, ")
            named = re.match(r"([A-Za-z_][\w.\[\]]*): (.+)$", message)
            if named:  # "lag: needs 8 values" raised by a model validator: name the field itself
                field, message = f"{field}.{named.group(1)}" if field != "scenario" else named.group(1), named.group(2)
        elif err["type"] in ("union_tag_invalid", "union_tag_not_found"):
            ctx = err.get("ctx", {})
            discriminator = ctx.get("discriminator", "type").replace("'", "")
            field = f"{field}.{'type' if discriminator.endswith('()') else discriminator}"  # a function: on type
            expected = ctx.get("expected_tags", "")
            message = (f"unknown type {ctx.get('tag')!r}" if err["type"] == "union_tag_invalid"
                       else "required field is missing") + (f"; expected one of {expected}" if expected else "")
        elif "input" in err and not isinstance(err["input"], (dict, list)):
            message = f"{message} (got {err['input']!r})"
        raise InputError(message, source=source, field=field) from None
    _check_finite(scenario.model_dump(mode="python"), source)
    return scenario


# Times at which something starts or stops may be infinite ("never"); every other number must
# be finite (inf/nan would otherwise fail deep inside the simulation, or silently give NaN).
_MAY_BE_INFINITE = {"t_end", "t_start", "t_brake", "cruise_time"}
#: Whole numbers beyond 2^53 are no count a scenario means (400 nines of runs overflowed
#: deep inside); a seed may use numpy's 128 bits.
_LARGEST = {"seed": 2**128}


def _check_finite(node: Any, source: str, path: str = "", key: str = "") -> None:
    if isinstance(node, dict):
        for k, v in node.items():
            _check_finite(v, source, f"{path}.{k}" if path else str(k), str(k))
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            _check_finite(v, source, f"{path}[{i}]", key)
    elif isinstance(node, float) and not math.isfinite(node):
        if math.isnan(node) or key not in _MAY_BE_INFINITE:
            raise InputError(f"must be a finite number (got {node})", source=source, field=path)
    elif isinstance(node, int) and not isinstance(node, bool) and abs(node) > _LARGEST.get(key, 2**53):
        digits = len(str(abs(node)))
        raise InputError(f"is too large ({digits} digits; at most {_LARGEST.get(key, 2**53):.3g})", source=source,
                         field=path)


# Tags of unions discriminated by a function (scenario/schema.py: Controller).
_CALLABLE_TAGS = {"adaptive", "plexe", "resilient", "dmpc", "component"}

# Labels pydantic puts in the location of an error inside one member of a plain union.
_UNION_LABEL = re.compile(r"^(float|int|str|bool|none|literal\[.*\]|[a-z-]+\[.*\]|constrained-\w+)$")


def _field_path(data: Any, loc: tuple) -> str:
    """Dotted field path of a pydantic error, without the union tags pydantic inserts."""
    parts: list[str] = []
    node = data
    for item in loc:
        if isinstance(item, str) and not (isinstance(node, dict) and item in node):
            if isinstance(node, dict) and node.get("type") == item:
                continue  # a discriminated-union tag, not a key of the file
            if isinstance(node, dict) and item in _CALLABLE_TAGS:
                continue  # the tag of a union discriminated by a function (schema.Controller)
            if _UNION_LABEL.match(item):
                continue  # the member of a plain union (float | list[float] ...) pydantic tried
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
        raise InputError(f"{item!r} is not of the form key=value", field="--set")
    key, raw = item.split("=", 1)
    key = key.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    except RecursionError:
        raise InputError(f"the value of {key} is nested too deeply", field="--set") from None
    set_key(data, key, value, f"--set {key}")


def set_key(data: dict, key: str, value: Any, field: str) -> None:
    """Set the dotted ``key`` (list items by index) of ``data`` to ``value``, creating tables."""
    parts = key.split(".")
    if not key or any(not p.strip() for p in parts):
        raise InputError(f"key {key!r} is empty or malformed (expected a.b.c=value)", field=field)
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = node[_list_index(node, part, field)]
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise InputError(f"{'.'.join(parts[:depth + 1])} is not a table", field=field)
    last = parts[-1]
    if isinstance(node, list):
        node[_list_index(node, last, field)] = value
    else:
        if last == "type" and node.get("type", value) != value:
            _drop_other_types_keys(data, parts[:-1], node, value)
        node[last] = value


def _drop_other_types_keys(data: dict, path: list[str], table: dict, new_type: Any) -> None:
    """A table whose type changes keeps only the keys its new type declares (scenario/retype.py)."""
    from .kinds import schema_of
    from .retype import kept_keys

    try:
        root = schema_of(data.get("kind", "platoon"))
    except InputError:
        return  # an unknown kind: validation says so
    keep = kept_keys(root, data, path, new_type)
    if keep is not None:
        for key in [k for k in table if k not in keep]:
            del table[key]


def _list_index(node: list, part: str, field: str) -> int:
    try:
        index = int(part)
    except ValueError:
        raise InputError(f"{part!r} must be a list index", field=field) from None
    if not 0 <= index < len(node):
        raise InputError(f"index {index} out of range (the list has {len(node)} items)", field=field)
    return index


def dump(scenario) -> str:
    """The resolved scenario as TOML (every default filled in)."""
    return tomli_w.dumps(scenario.model_dump(mode="json", exclude_none=True))
