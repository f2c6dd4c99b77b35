"""What is wrong with params, in words: pydantic's validation errors → issues naming the table,
the key, the rule and the value.

The rule is read from the field's annotation, so it is the whole rule and not only the bound that
failed: ``Annotated[int, Field(ge=1, le=1000)]`` is "an integer in [1, 1000]",
``tuple[PositiveFinite, ...]`` "an array of finite numbers > 0", ``Literal["sqp", "thesis-ch4"]``
"one of 'sqp', 'thesis-ch4'", a ``Check`` its own words. An ``Issue`` reads two ways: inside a
table, what constructing params raises (``[track] cycles = 0: must be an integer in [1, 1000]``),
and inside a file, what loading an experiment raises (``<file>: table [track]: key 'cycles' must
be an integer in [1, 1000], got 0 (int)``).
"""
from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from pydantic import ValidationError
from pydantic.fields import FieldInfo

from pipeline.params.rules import Check, Refusal


class _NoValue:
    def __repr__(self) -> str:
        return "NO_VALUE"


NO_VALUE = _NoValue()
"""An issue about a table as a whole, or a key that was not given, has no value to show."""


@dataclass(frozen=True)
class Issue:
    """One thing wrong with params.

    Attributes:
        table: the table the key is in (``optimise``, ``optimise.thesis_ch5``).
        text: what is wrong, read after the key (``must be an integer ≥ 2``) or, without a key,
            on its own (``unknown key 'max_iter'; valid keys: …``, a rule across fields).
        key: the key (``cycles``, ``weights[1]``, ``markers.head_top``), or None.
        value: the value given for it (``NO_VALUE`` when there is none to show).
        path: where the value is in the table's data (``("solver", "max_iterations")``,
            ``("weights", 1)``): what names the file that set it.
    """

    table: str
    text: str
    key: str | None = None
    value: Any = NO_VALUE
    path: tuple = ()

    def in_table(self) -> str:
        """``[track] cycles = 0: must be an integer in [1, 1000]``."""
        if self.key is None:
            return f"[{self.table}] {self.text}"
        shown = "" if self.value is NO_VALUE else f" = {self.value!r}"
        return f"[{self.table}] {self.key}{shown}: {self.text}"

    def in_file(self, origin: str) -> str:
        """``<origin>: table [track]: key 'cycles' must be an integer in [1, 1000], got 0 (int)``."""
        if self.key is None:
            return f"{origin}: table [{self.table}]: {self.text}"
        got = "" if self.value is NO_VALUE else f", got {show(self.value)}"
        return f"{origin}: table [{self.table}]: key {self.key!r} {self.text}{got}"


def show(value: Any) -> str:
    """A value as messages show it: its repr and its type (``'40' (str)``)."""
    return f"{value!r} ({type(value).__name__})"


def issues(cls: type, table: str, error: ValidationError, data: Mapping | None = None,
           skip: int = 0) -> tuple[Issue, ...]:
    """The issues of ``error``, raised validating params ``cls`` for ``table``.

    ``data`` is the table as given (for showing values as they were written); without it the
    values are pydantic's inputs. ``skip`` leading items of every error location are dropped (a
    wrapper's own field).
    """
    found: list[Issue] = []
    for err in error.errors():
        loc = tuple(err["loc"])[skip:]
        if err["type"] == "missing" and loc and isinstance(loc[-1], int):
            loc = loc[:-1]  # an array too short for its fixed length: the array is at fault
        issue = _issue(cls, table, err, loc, data)
        if issue not in found:
            found.append(issue)
    return tuple(found)


def words(annotation: Any) -> str:
    """What a value of ``annotation`` must be, in words (``an integer ≥ 2``)."""
    return _phrase(annotation)[0]


def init_fields(cls: type) -> dict[str, Any]:
    """A params dataclass's keys → their annotations (extras such as ``Field`` constraints kept)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    return {f.name: hints.get(f.name, Any) for f in dataclasses.fields(cls) if f.init}


def _issue(cls: type, table: str, err: Mapping, loc: tuple, data: Mapping | None) -> Issue:
    at = _walk(cls, loc)
    tables = ".".join([table, *at.tables])
    path = tuple(at.path)
    cause = (err.get("ctx") or {}).get("error")
    if at.unknown is not None:
        return Issue(tables, unknown_key(at.key, at.unknown), path=path)
    if isinstance(cause, Refusal):
        if at.key is not None:  # refused by a nested table's rules: the key is in that table
            tables = f"{tables}.{at.key}"
        return Issue(tables, cause.text, key=cause.key, value=cause.value,
                     path=path + tuple(cause.key.split(".")))
    value = _lookup(data, path, err.get("input", NO_VALUE))
    if err["type"] in ("value_error", "assertion_error"):
        text = str(cause) if cause is not None else err["msg"]
        if at.key is None or params_class(at.annotation) is not None:
            where = tables if at.key is None else f"{tables}.{at.key}"
            return Issue(where, text, path=path)
        return Issue(tables, text, key=at.key, value=value, path=path)
    if at.key is None:
        return Issue(tables, err["msg"], path=path)
    return Issue(tables, f"must be {words(at.annotation)}", key=at.key, value=value, path=path)


def unknown_key(key: str, cls: type) -> str:
    """``unknown key 'max_iter'; valid keys: max_iterations, tol (did you mean 'max_iterations'?)``."""
    valid = list(init_fields(cls))
    close = difflib.get_close_matches(key, valid, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown key {key!r}; valid keys: {', '.join(valid) or '(none)'}{hint}"


@dataclass
class _Place:
    tables: list = dataclasses.field(default_factory=list)   # nested tables below the root
    key: str | None = None                                   # the key inside the last table
    annotation: Any = None                                   # the key's annotation
    path: list = dataclasses.field(default_factory=list)     # data path in the root table
    unknown: type | None = None                              # the params class lacking ``key``


def _walk(cls: type, loc: tuple) -> _Place:
    """Follow an error location through the annotations: which table, which key, which type."""
    place = _Place(annotation=cls)
    for item in loc:
        bare, _, _ = _unwrap(place.annotation)
        origin, args = typing.get_origin(bare), typing.get_args(bare)
        nested = params_class(bare)
        if _is_union(bare):
            break  # the rest of the location names a member of the union
        if nested is not None and isinstance(item, str):
            if place.key is not None:
                place.tables.append(place.key)
            place.path.append(item)
            fields = init_fields(nested)
            if item not in fields:
                place.key, place.unknown = item, nested
                return place
            place.key, place.annotation = item, fields[item]
        elif isinstance(item, int) and (bare in (tuple, list) or origin in (tuple, list)):
            place.path.append(item)
            place.key = f"{place.key}[{item}]"
            if not args:
                place.annotation = Any
            elif origin is list or (len(args) == 2 and args[1] is Ellipsis):
                place.annotation = args[0]
            else:
                place.annotation = args[item] if item < len(args) else Any
        elif bare is dict or origin is dict:
            place.path.append(item)
            place.key = f"{place.key}.{item}"
            place.annotation = args[1] if len(args) == 2 else Any
        else:
            break
    return place


def _lookup(data: Mapping | None, path: tuple, fallback: Any) -> Any:
    if data is None:
        return fallback
    value: Any = data
    for item in path:
        try:
            value = value[item]
        except (KeyError, IndexError, TypeError):
            return fallback
    return value


def params_class(annotation: Any) -> type | None:
    """The dataclass ``annotation`` declares (through ``Annotated`` and ``| None``), or None."""
    bare = _unwrap(annotation)[0]
    return bare if isinstance(bare, type) and dataclasses.is_dataclass(bare) else None


def _is_union(annotation: Any) -> bool:
    return typing.get_origin(annotation) in (typing.Union, types.UnionType)


def _unwrap(annotation: Any) -> tuple[Any, dict, Check | None]:
    """(the annotation without ``Annotated`` and ``| None``, its constraints, its ``Check``)."""
    metadata: list = []
    while True:
        if typing.get_origin(annotation) is typing.Annotated:
            metadata.extend(annotation.__metadata__)
            annotation = annotation.__origin__
            continue
        if _is_union(annotation):
            members = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(members) == 1:
                annotation = members[0]
                continue
        break
    constraints: dict = {}
    check = None
    for item in metadata:
        if isinstance(item, Check):
            check = item
            continue
        for m in ([item] if not isinstance(item, FieldInfo) else item.metadata):
            for name in ("gt", "ge", "lt", "le", "min_length", "max_length", "allow_inf_nan"):
                if getattr(m, name, None) is not None:
                    constraints[name] = getattr(m, name)
    return annotation, constraints, check


def _phrase(annotation: Any) -> tuple[str, str | None]:
    """(singular, plural or None when it has none) words for values of ``annotation``."""
    bare, c, check = _unwrap(annotation)
    if check is not None:
        return check.words(), None
    origin, args = typing.get_origin(bare), typing.get_args(bare)
    if bare is Any:
        return "a value", "values"
    if _is_union(bare):
        return " or ".join(_phrase(a)[0] for a in args if a is not type(None)), None
    if origin is typing.Literal:
        return f"one of {', '.join(repr(a) for a in args)}", None
    if bare is bool:
        return "true or false", None
    if bare is int:
        b = _bounds(c)
        return f"an integer{b}", f"integers{b}"
    if bare is float:
        noun, b = ("finite number" if c.get("allow_inf_nan") is False else "number"), _bounds(c)
        return f"a {noun}{b}", f"{noun}s{b}"
    if bare is str:
        noun = "non-empty string" if c.get("min_length", 0) >= 1 else "string"
        return f"a {noun}", f"{noun}s"
    if bare in (tuple, list) or origin in (tuple, list):
        return _array(args, c, variadic=origin is list or not args or (len(args) == 2 and args[1] is Ellipsis)), None
    if bare is dict or origin is dict:
        return ("a non-empty table" if c.get("min_length", 0) >= 1 else "a table"), "tables"
    nested = params_class(bare)
    if nested is not None:
        return f"a table of {nested.__name__} params", None
    name = getattr(bare, "__name__", str(bare))
    return f"a {name}", None


def _array(args: Sequence, c: dict, variadic: bool) -> str:
    if not args:
        return "an array"
    if variadic:
        singular, plural = _phrase(args[0])
        items = plural if plural is not None else f"items each {singular}"
        low, high = c.get("min_length", 0), c.get("max_length")
        if high is not None and high == low:
            return f"an array of {low} {items}"
        if low >= 1:
            return f"a non-empty array of {items}" if low == 1 else f"an array of at least {low} {items}"
        return f"an array of {items}"
    phrases = [_phrase(a) for a in args]
    if all(p == phrases[0] for p in phrases) and phrases[0][1] is not None:
        return f"an array of {len(args)} {phrases[0][1]}"
    return f"an array of {len(args)}: ({', '.join(p[0] for p in phrases)})"


def _bounds(c: dict) -> str:
    low = ("(", c["gt"]) if "gt" in c else ("[", c["ge"]) if "ge" in c else None
    high = (")", c["lt"]) if "lt" in c else ("]", c["le"]) if "le" in c else None
    if low and high:
        return f" in {low[0]}{_number(low[1])}, {_number(high[1])}{high[0]}"
    if low:
        return f" {'>' if low[0] == '(' else '≥'} {_number(low[1])}"
    if high:
        return f" {'<' if high[0] == ')' else '≤'} {_number(high[1])}"
    return ""


def _number(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)
