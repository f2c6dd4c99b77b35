"""Declaring stage params and reading an experiment file's table into them.

``@stage_params("track")`` makes a class of annotated fields, each with a default, a pydantic
dataclass: frozen, strict (an integer is not a bool, a string not a number; an integer is
accepted where a float is declared and becomes a float), unknown keys refused. The annotations
carry the value rules (``pipeline.params.rules``); a rule across fields is a ``model_validator``
raising ``Refusal``. Constructing one with a bad value raises ``InvalidParams`` (a ``ParamError``)
whose message names the table and the key: ``[track] cycles = 0: must be an integer in [1, 1000]``.

``from_table`` validates a table of an experiment file against the same schema: TOML values are
read as JSON ones, so an array becomes the declared tuple, a table the declared nested params,
and nothing else is converted.
"""
from __future__ import annotations

import datetime
import functools
import json
from typing import Any, Callable, Mapping

import pydantic
import pydantic.dataclasses
from pydantic import ConfigDict, ValidationError

from pipeline.errors import InvalidParams
from pipeline.params.issues import issues

STRICT = ConfigDict(strict=True, extra="forbid")
"""Params config: strict types, unknown keys refused."""


def stage_params(table: str) -> Callable[[type], type]:
    """Class decorator: a frozen, strict pydantic dataclass whose bad values raise
    ``InvalidParams`` naming ``table`` (the experiment-file table, ``optimise.thesis_ch5`` for a
    nested one) and the key."""

    def declare(cls: type) -> type:
        params = pydantic.dataclasses.dataclass(frozen=True, config=STRICT)(cls)
        validated_init = params.__init__

        @functools.wraps(validated_init)
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            try:
                validated_init(self, *args, **kwargs)
            except ValidationError as exc:
                raise InvalidParams(issues(params, table, exc)) from None

        params.__init__ = __init__
        params.params_table = table
        return params

    return declare


def from_table(cls: type, table: str, data: Mapping) -> Any:
    """Params ``cls`` from ``data``, an experiment file's (merged) table ``table``.

    ``cls`` is a ``stage_params`` class or a plain dataclass (validated with ``STRICT``). Raises
    ``InvalidParams`` whose issues carry where each bad value is in ``data``; a ``ParamError`` or
    ``UnknownNameError`` a validator raises passes through as it is.
    """
    text = json.dumps({"table": data}, default=_json_value)
    try:
        return _wrapper(cls).model_validate_json(text).table
    except ValidationError as exc:
        raise InvalidParams(issues(cls, table, exc, data, skip=1)) from None


@functools.cache
def _wrapper(cls: type) -> type[pydantic.BaseModel]:
    """A model with one field of type ``cls``: how a plain dataclass gets the strict config too."""
    return pydantic.create_model(f"{cls.__name__}Table", __config__=STRICT, table=(cls, ...))


def _json_value(value: Any) -> Any:
    """A TOML date or time, which JSON has not: an object no scalar or array field accepts."""
    if isinstance(value, (datetime.date, datetime.time)):
        return {"toml date or time": value.isoformat()}
    raise TypeError(f"{type(value).__name__} is not a TOML value")
