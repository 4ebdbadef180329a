"""The config fields as the command line sees them: parsed from strings (`--sac.batch-size 64`), and
listed with their types, defaults and docstrings (`dcct train --help-config`)."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import types
import typing
from typing import Any

from dcct.errors import DcctError
from dcct.train.config import TrainConfig, _is_dataclass_type, all_fields, field_types
from dcct.train.levers import spelled_flag
from dcct.train.levers.base import flag as _flag


def parse_value(text: str, tp: Any, name: str) -> Any:
    """Parse a command-line string into a field's type (int, float, str, bool, Optional, Literal)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if type(None) in args and text.lower() in ("none", "null"):
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return parse_value(text, inner, name)
    if origin is typing.Literal:
        if text not in args:
            raise DcctError(f"{_flag(name)}: {text!r} is not one of " + ", ".join(map(str, args)))
        return text
    try:
        if tp is bool:
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if tp is int:
            return int(text.replace("_", ""))
        if tp is float:
            return float(text)
    except ValueError:
        raise DcctError(f"{_flag(name)}: {text!r} is not a valid {tp.__name__}") from None
    return text


def describe_fields() -> str:
    """One line per config field: dotted name, type, default (paper preset) and docstring."""
    docs = field_docs()
    lines = []
    default = TrainConfig().to_dict()
    for name, tp in all_fields().items():
        value: Any = default
        for part in name.split("."):
            value = value[part]
        type_name = getattr(tp, "__name__", str(tp).replace("typing.", ""))
        lines.append(f"{spelled_flag(name):34s} {type_name:12s} {value!r:>12}  {docs.get(name, '')}")
    return "\n".join(lines)


def field_docs() -> dict[str, str]:
    """Field docstrings (the string literal after each field), read from the source, by dotted name."""
    out: dict[str, str] = {}
    for prefix, cls in _config_sections(TrainConfig):
        # Base classes first, so that a subclass's own docstring for a field wins.
        for base in reversed([c for c in cls.__mro__ if dataclasses.is_dataclass(c)]):
            out.update({prefix + name: doc for name, doc in _class_field_docs(base).items()})
    return out


def _class_field_docs(cls: type) -> dict[str, str]:
    (node,) = ast.parse(inspect.getsource(cls)).body
    assert isinstance(node, ast.ClassDef)
    return {
        field.target.id: " ".join(str(doc.value.value).split())
        for field, doc in itertools.pairwise(node.body)
        if isinstance(field, ast.AnnAssign)
        and isinstance(field.target, ast.Name)
        and isinstance(doc, ast.Expr)
        and isinstance(doc.value, ast.Constant)
    }


def _config_sections(cls: type, prefix: str = "") -> list[tuple[str, type]]:
    """(dotted prefix, dataclass) for `cls` and every section nested in it."""
    out = [(prefix, cls)]
    for name, tp in field_types(cls).items():
        if _is_dataclass_type(tp):
            out += _config_sections(tp, f"{prefix}{name}.")
    return out
