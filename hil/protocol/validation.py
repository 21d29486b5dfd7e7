"""One dialect for every validated input: the pydantic models of runs and scenarios (strict, no
unknown keys, ranges in the fields), their errors as ``ConfigError`` messages that name the key and
the value, and the run-key tables of docs/scenarios.md generated from the models.

A message reads ``key=value must be > 0``, ``key='x' is not one of a, b``, ``key must be true or
false, got 'False'``, ``key must be a list of 3 numbers, got [...]``, ``unknown run key 'zetta'
(did you mean 'zeta'?)``, a field validator's own sentence, always with the key as the file writes it
(``gains.c2``, ``sensor_noise[1]``).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable
from typing import Annotated, Any, Literal, get_args, get_origin

from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict, ValidationError
from pydantic_core import ErrorDetails

from hil.errors import ConfigError

Number = Annotated[float, Strict(), AllowInfNan(False)]  # an int or a float, finite; not a bool or a string
Integer = Annotated[int, Strict()]
Flag = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]


# a list (or tuple) of n numbers, kept as a tuple
Vector2 = Annotated[tuple[Number, Number], Field(strict=False)]
Vector3 = Annotated[tuple[Number, Number, Number], Field(strict=False)]
Vector4 = Annotated[tuple[Number, Number, Number, Number], Field(strict=False)]
Vector5 = Annotated[tuple[Number, Number, Number, Number, Number], Field(strict=False)]


class Model(BaseModel):
    """The base of every validated input: strict types, no unknown keys, immutable."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


def suggest(key: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest known key, or nothing."""
    close = difflib.get_close_matches(key, sorted(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _where(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif not part.startswith(("function-", "tagged-union", "literal[")):
            out += f".{part}" if out else part
    return out


def _number(x: float) -> str:
    return f"{x:g}" if isinstance(x, (int, float)) and math.isfinite(x) else repr(x)


def _message(err: ErrorDetails, model: type[BaseModel] | None, unknown: str, path: str = "", suffix: str = "") -> str:
    """One pydantic error in the project's dialect; ``path`` prefixes the key (``plant.``),
    ``suffix`` follows an unknown key's suggestion."""
    kind, value, ctx = err["type"], err.get("input"), err.get("ctx") or {}
    where = path + _where(err["loc"])
    if kind == "extra_forbidden":
        key = str(err["loc"][-1])
        fields = _fields_at(model, err["loc"][:-1])
        return f"unknown {unknown} key {where!r}{suffix}{suggest(key, fields)}"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    if kind in ("bool_type", "bool_parsing"):
        return f"{where} must be true or false, got {value!r}"
    if kind in ("float_type", "float_parsing", "finite_number", "int_from_float"):
        return f"{where} must be a finite number, got {value!r}"
    if kind in ("int_type", "int_parsing"):
        return f"{where} must be an integer, got {value!r}"
    if kind in ("string_type",):
        return f"{where} must be a string, got {value!r}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"{where} must be a table, got {value!r}"
    if kind in ("tuple_type", "too_short", "too_long", "list_type"):
        n = _length_at(model, err["loc"])
        if n:
            return f"{where} must be a list of {n} numbers, got {value!r}"
        return f"{where} must be a list, got {value!r}"
    if kind == "literal_error":
        expected = ", ".join(x.strip().strip("'") for x in ctx["expected"].replace(" or ", ", ").split(","))
        return f"{where}={value!r} is not one of {expected}"
    bounds = {"greater_than": ("> ", "gt"), "greater_than_equal": (">= ", "ge"), "less_than": ("< ", "lt"),
              "less_than_equal": ("<= ", "le")}
    if kind in bounds:
        words, key = bounds[kind]
        return f"{where}={value!r} must be {words}{_number(ctx[key])}"
    if kind == "missing" and isinstance(err["loc"][-1], int):  # a list too short
        n = _length_at(model, err["loc"][:-1])
        return f"{path}{_where(err['loc'][:-1])} must be a list of {n} numbers, got {value!r}"
    if kind == "missing":
        return f"{where} is required"
    return f"{where}={value!r}: {err['msg']}"


def _fields_at(model: type[BaseModel] | None, loc: tuple) -> list[str]:
    """The field names of the (sub)model at ``loc``, for suggestions."""
    for part in loc:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return list(model.model_fields) if model else []
        annotation = model.model_fields[part].annotation
        model = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None
    return list(model.model_fields) if model else []


def _length_at(model: type[BaseModel] | None, loc: tuple) -> int | None:
    field = model.model_fields.get(str(loc[0])) if model and loc else None
    if field is None:
        return None
    args = getattr(field.annotation, "__args__", ())
    return len(args) if args and Ellipsis not in args else None


def config_error(exc: ValidationError, model: type[BaseModel] | None = None, unknown: str = "run",
                 prefix: str = "", path: str = "", suffix: str = "") -> ConfigError:
    """The first error of ``exc`` as a ConfigError in the project's dialect (``prefix`` before the
    message, ``path`` before the key, ``suffix`` after an unknown key)."""
    return ConfigError(prefix + _message(exc.errors()[0], model, unknown, path, suffix))


def validate(model: type[BaseModel], data: Any, unknown: str = "run", prefix: str = "", path: str = "",
             suffix: str = "") -> Any:
    """``model`` built from ``data``; ConfigError at the first bad key or value (config_error)."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise config_error(exc, model, unknown, prefix, path, suffix) from None


def key_table(model: type[BaseModel], skip: Iterable[str] = ()) -> str:
    """The markdown table of a model's keys: key, values, default, meaning (from its fields), the
    model's own fields first, then those of its bases."""
    rows = ["| key | values | default | meaning |", "| --- | --- | --- | --- |"]
    own = [name for name in model.__annotations__ if name in model.model_fields]
    for name in [*own, *(n for n in model.model_fields if n not in own)]:
        field = model.model_fields[name]
        if name in skip:
            continue
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        values = extra.get("values") or _choices(field.annotation)
        default = extra.get("shown", None)
        if default is None:
            default = "" if field.is_required() else _shown(field.get_default(call_default_factory=True))
        rows.append(f"| `{name}` | {values} | {default} | {field.description or ''} |")
    return "\n".join(rows)


def _choices(annotation: Any) -> str:
    """``a``, ``b``: the values of a Literal annotation (none for any other)."""
    if get_origin(annotation) is not Literal:
        return ""
    return ", ".join(f"`{v}`" for v in get_args(annotation))


def _shown(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'`"{value}"`' if value else '`""`'
    if isinstance(value, tuple):
        return "`[" + ", ".join(_shown_number(v) for v in value) + "]`"
    if isinstance(value, (int, float)):
        return f"`{_shown_number(value)}`"
    return f"`{value}`"


def _shown_number(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)
