"""Which keys a component table keeps when ``--set TABLE.type=NEW`` changes its type.

A table such as ``network.latency`` is one member of a tagged union (constant: ``value``;
uniform: ``low``, ``high``). Setting its ``type`` alone kept the old member's keys, so
``--set network.latency.type=uniform --set network.latency.low=0.01 ...`` failed on the
leftover ``value`` (issue 31). The keys the new member declares are kept (a key set
before the type survives), the others dropped: this walks the schema along the key's path.
"""

from __future__ import annotations

import types
import typing
from typing import Any

from pydantic import BaseModel


def _models(annotation) -> list:
    """The pydantic models (and list item annotations, as ("list", item)) an annotation may hold."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _models(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        return [m for arg in typing.get_args(annotation) for m in _models(arg)]
    if origin is list:
        args = typing.get_args(annotation)
        return [("list", args[0])] if args else []
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return []


def _type_values(model: type[BaseModel]) -> tuple:
    field = model.model_fields.get("type")
    if field is None:
        return ()
    return tuple(v for arg in (field.annotation,) for v in (typing.get_args(arg) if typing.get_origin(arg)
                                                              is typing.Literal else ()))


def _member(candidates: list, type_name: Any):
    """The candidate model a table of ``type = type_name`` is (the only one if there is one)."""
    models = [m for m in candidates if not isinstance(m, tuple)]
    if len(models) == 1:
        return models[0]
    matching = [m for m in models if type_name in _type_values(m)]
    return matching[0] if len(matching) == 1 else None


def _field(model: type[BaseModel], key: str):
    for name, field in model.model_fields.items():
        if key in (name, field.alias):
            return field
    return None


def kept_keys(root: type[BaseModel], data: dict, path: list[str], new_type: Any) -> set[str] | None:
    """The keys of the table at ``path`` that its member of type ``new_type`` declares; None when
    the path or the type is not found in the schema (then nothing is dropped: validation speaks)."""
    candidates: list = [root]
    node: Any = data
    for part in path:
        if isinstance(node, list):
            lists = [m for m in candidates if isinstance(m, tuple)]
            if not lists or not part.isdigit() or int(part) >= len(node):
                return None
            candidates, node = _models(lists[0][1]), node[int(part)]
            continue
        model = _member(candidates, node.get("type") if isinstance(node, dict) else None)
        field = _field(model, part) if model is not None else None
        if field is None or not isinstance(node, dict):
            return None
        candidates, node = _models(field.annotation), node.get(part)
    model = _member(candidates, new_type)
    if model is None or new_type not in _type_values(model):
        return None
    return {name for name in model.model_fields} | {f.alias for f in model.model_fields.values() if f.alias}
