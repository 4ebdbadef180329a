"""Config trees from files (``--config``, a run's config.json, a checkpoint's or a policy's config)
checked before they become a config: bounded in size and depth, each section an object, each value
of its field's type."""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from pathlib import Path
from typing import Any

from dcct.errors import DcctError

#: A config is two levels of sections deep; the bounds leave room and stop a hostile file early.
MAX_DEPTH = 8
MAX_STRING = 4096
MAX_ITEMS = 2000
MAX_FILE_BYTES = 1 << 20


def read_json(path: Path, what: str) -> Any:
    """The JSON in `path` (at most `MAX_FILE_BYTES`), or a one-line `DcctError` naming `what` and the problem."""
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise DcctError(f"{what} {path} is over {MAX_FILE_BYTES >> 20} MiB, far more than a config; pass a config")
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DcctError(f"{what} {path} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DcctError(
            f"{what} {path} cannot be read ({getattr(exc, 'strerror', None) or exc}); pass a JSON file"
        ) from None
    except RecursionError:
        raise DcctError(f"{what} {path} is nested too deeply to be a config (at most {MAX_DEPTH} levels)") from None
    except json.JSONDecodeError as exc:
        raise DcctError(f"{what} {path} is not valid JSON ({exc})") from None
    except ValueError as exc:  # Python's limit on an int's digits (sys.get_int_max_str_digits)
        raise DcctError(
            f"{what} {path} holds a number too long to read ({str(exc).split(';')[0]}); no config value needs one"
        ) from None


def _check_bounds(value: Any, where: str, depth: int, count: list[int]) -> None:
    count[0] += 1
    if count[0] > MAX_ITEMS:
        raise DcctError(f"config holds more than {MAX_ITEMS} entries; a config has about 100")
    if depth > MAX_DEPTH:
        raise DcctError(f"config {where} is nested more than {MAX_DEPTH} levels deep; a config has 3")
    if isinstance(value, str) and len(value) > MAX_STRING:
        raise DcctError(f"config {where} is a string of {len(value)} characters, over {MAX_STRING}")
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                raise DcctError(f"config {where} has a key {key!r} that is not a string")
            _check_bounds(item, f"{where}.{key}" if where else key, depth + 1, count)
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _check_bounds(item, f"{where}[{i}]", depth + 1, count)


def _fits(value: Any, tp: Any) -> bool:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return any(_fits(value, a) for a in args)
    if origin is typing.Literal:
        return value in args
    if tp is type(None):
        return value is None
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    if origin in (tuple, list):
        return isinstance(value, list | tuple)
    return True  # a type this check does not know: the config's own validation decides


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _check_types(data: dict[str, Any], cls: type, prefix: str) -> None:
    hints = typing.get_type_hints(cls)
    for key, value in data.items():
        tp = hints.get(key)
        if tp is None:
            continue  # an unknown or renamed field: the config's own code names it
        name = prefix + key
        if isinstance(tp, type) and dataclasses.is_dataclass(tp):
            if not isinstance(value, dict):
                raise DcctError(
                    f"config section {name!r} must be an object of fields, got {type(value).__name__} {value!r:.40}"
                )
            _check_types(value, tp, name + ".")
        elif not _fits(value, tp):
            raise DcctError(
                f"config field {name!r} must be {_type_name(tp)}, got {type(value).__name__} {value!r:.40}; "
                "fix it in the file"
            )


def check_config_tree(data: Any, cls: type) -> dict[str, Any]:
    """Refuse a config tree that is not an object, is too big or deep, or has a value of the wrong type
    for its field in dataclass `cls` (sections recursively)."""
    if not isinstance(data, dict):
        raise DcctError(f"a config must be a JSON object, got {type(data).__name__}")
    _check_bounds(data, "", 0, [0])
    _check_types(data, cls, "")
    return data
