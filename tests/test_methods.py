"""Claims about the optimise stage's methods behind one interface (``pipeline.optimise.methods``):

- every method names the problem it solves; each thesis method owns a params class, read from its
  own ``[optimise.<table>]`` sub-table, and the core SQP has none (its settings are ``[optimise]``'s);
- an unknown method is refused with the list of methods;
- every thesis method runs on the core's sampled problem (none is posed on the two-link body).
"""
from __future__ import annotations

import pytest

from pipeline.errors import ParamError, UnknownNameError
from pipeline.optimise import methods
from stages import optimise as stage


def test_every_method_names_its_problem_and_owns_its_params():
    assert methods.names()[0] == "sqp"
    assert set(methods.names()) == {"sqp", "thesis-ch4", "thesis-ch5", "thesis-ch6"}
    assert {m.name: m.problem for m in methods.METHODS.values()} == {
        "sqp": "core", "thesis-ch4": "sampled", "thesis-ch5": "sampled", "thesis-ch6": "sampled"}
    for m in methods.METHODS.values():
        if m.problem == "core":
            assert m.params is None and m.solve is None
            continue
        params = stage.OptimiseParams(method=m.name)
        assert isinstance(params.method_params(), m.params)
        assert m.params_table == m.name.replace("-", "_")
        assert callable(m.solve)
        assert params.method_params().samples >= 0          # n of the sampled cycle (0: the stage's N)


def test_an_unknown_method_is_refused_with_the_list():
    with pytest.raises(UnknownNameError, match="thesis-ch7.*sqp, thesis-ch4, thesis-ch5, thesis-ch6"):
        methods.method("thesis-ch7")


def test_the_series_methods_refuse_reduced_coordinates_they_do_not_keep():
    for name in ("thesis-ch4", "thesis-ch6"):
        with pytest.raises(ParamError, match=rf"\[optimise\] use_reduced_coordinates = True: must be false.*{name}"):
            stage.OptimiseParams(method=name, use_reduced_coordinates=True)
    assert stage.OptimiseParams(method="sqp", use_reduced_coordinates=True).use_reduced_coordinates
