"""Stage params: frozen, strictly typed pydantic dataclasses, validated once.

Modules, and the names a user imports from them (the names of ``rules`` and ``schema`` also from here):

- ``schema``  declaring params (``@stage_params("track")``) and reading an experiment table into them:
  ``stage_params``, ``from_table``, ``STRICT``
- ``rules``   the value rules annotations use besides pydantic's ``Field``: ``Check``, ``Refusal``, ``Count``,
  ``Fraction``, ``NonNegative``, ``Positive``, ``PositiveFinite``
- ``issues``  what pydantic refuses → messages naming the table, the key, the rule in words and the value:
  ``issues``, ``Issue``
"""
from pipeline.params.rules import Check, Count, Fraction, NonNegative, Positive, PositiveFinite, Refusal
from pipeline.params.schema import STRICT, from_table, stage_params

__all__ = ["Check", "Count", "Fraction", "NonNegative", "Positive", "PositiveFinite", "Refusal", "STRICT",
           "from_table", "stage_params"]
