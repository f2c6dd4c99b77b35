"""The value rules params annotations use, besides pydantic's own ``Field`` constraints.

``Check(rule, ok)`` is a rule in words and its predicate (``Annotated[int, Check("0 or an
integer ≥ 10", lambda n: n == 0 or n >= 10)]``): pydantic runs it after the type is checked, and
the words are what a message says the value must be. ``Refusal(key, text, value)`` is what a
rule that ties several fields together raises (from a ``model_validator``), naming the key it
blames. The aliases are the ranges most fields need; units are the field's (see its docstring).
"""
from __future__ import annotations

from typing import Annotated, Any, Callable

from pydantic import Field
from pydantic_core import core_schema

Positive = Annotated[float, Field(gt=0)]
"""A number > 0."""
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False)]
"""A finite number > 0."""
NonNegative = Annotated[float, Field(ge=0)]
"""A number ≥ 0."""
Fraction = Annotated[float, Field(ge=0, le=1)]
"""A number in [0, 1]."""
Count = Annotated[int, Field(ge=0)]
"""An integer ≥ 0."""


class Check:
    """A rule pydantic's constraints cannot say: ``ok(value)`` decides, ``rule`` says it in words
    (a string, or a function returning one when the choices are only known at validation time,
    such as the robots found on disk). Refused values raise ``ValueError("must be <rule>")``."""

    __slots__ = ("rule", "ok")

    def __init__(self, rule: str | Callable[[], str], ok: Callable[[Any], bool]):
        self.rule, self.ok = rule, ok

    def words(self) -> str:
        """What a value must be, e.g. ``0 or an integer ≥ 10``."""
        return self.rule() if callable(self.rule) else self.rule

    def __get_pydantic_core_schema__(self, source: Any, handler: Callable) -> core_schema.CoreSchema:
        return core_schema.no_info_after_validator_function(self._validate, handler(source))

    def _validate(self, value: Any) -> Any:
        if not self.ok(value):
            raise ValueError(f"must be {self.words()}")
        return value

    def __repr__(self) -> str:
        return f"Check({self.words()!r})"


class Refusal(ValueError):
    """A rule across fields refused the params: ``key`` is the field it blames (``harmonics``,
    ``markers.head_top``), ``text`` what is wrong, read after the key (``must be < samples_per_cycle
    / 2 = 20``), ``value`` the value that key has."""

    def __init__(self, key: str, text: str, value: Any):
        super().__init__(f"{key} = {value!r}: {text}")
        self.key, self.text, self.value = key, text, value
