"""Stage params: frozen, strictly typed pydantic dataclasses, validated once.

``schema`` declares them (``@stage_params("simulate")``) and reads an experiment file's table
into them; ``rules`` is the vocabulary of value rules their annotations use (pydantic's
``Field`` constraints, ``Check``, ``Refusal``, the common ranges); ``issues`` turns what pydantic
refuses into the messages the project shows (the table, the key, the rule in words, the value).
"""
from pipeline.params.rules import Check, Count, Fraction, NonNegative, Positive, PositiveFinite, Refusal
from pipeline.params.schema import STRICT, from_table, stage_params

__all__ = ["Check", "Count", "Fraction", "NonNegative", "Positive", "PositiveFinite", "Refusal", "STRICT",
           "from_table", "stage_params"]
