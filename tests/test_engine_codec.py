"""Artefacts survive the trip to disk exactly, and their hashes mean what they should."""
from __future__ import annotations

import io
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from pipeline.engine import codec, hashing
from pipeline.engine.store import ArtefactStore
from pipeline.errors import CacheCorruption


@dataclass(frozen=True)
class Inner:
    a: np.ndarray
    n: int
    name: str


@dataclass(frozen=True)
class Outer:
    inner: Inner
    items: tuple  # tuple[Inner, ...]
    history: dict  # name → array
    settings: dict
    variables: tuple
    ratio: float
    ok: bool
    nothing: None = None
    extra: list = field(default_factory=list)


def _sample() -> Outer:
    rng = np.random.default_rng(0)
    return Outer(
        inner=Inner(a=rng.normal(size=(2, 3)).astype(np.float32), n=7, name="θ1"),
        items=(Inner(np.arange(4, dtype=np.int8), 1, "a"),
               Inner(np.asfortranarray(rng.normal(size=(3, 2))), 2, "b"),
               Inner(np.zeros((0, 4)), 3, "empty")),
        history={"cost": np.array([3.0, 2.0, 1.5]), "qp.iters": np.array([5, 4, 4]),
                 "a/b": np.array(2.5)},
        settings={"m": 1, "j": [0.5, None, True], "nested": {"x": 1.0, "y": "z"}, "nan": math.nan,
                  "inf": -math.inf},
        variables=("theta1", "theta2"),
        ratio=np.float64(0.1),
        ok=np.bool_(True),
        extra=[1, (2, 3)],
    )


def _round_trip(value, output_type):
    buf = io.BytesIO()
    codec.write(codec.encode(value), buf)
    buf.seek(0)
    return codec.decode(codec.read(buf), output_type)


def _assert_same(a, b):
    assert type(a) is type(b), (type(a), type(b))
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    elif isinstance(a, dict):
        assert set(a) == set(b)
        for k in a:
            _assert_same(a[k], b[k])
    elif hasattr(a, "__dataclass_fields__"):
        for k in a.__dataclass_fields__:
            _assert_same(getattr(a, k), getattr(b, k))
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b)
    else:
        assert a == b


def test_round_trip_of_nested_dataclasses_tuples_and_dicts_of_arrays_is_exact():
    original = _sample()
    back = _round_trip(original, Outer)
    # numpy scalars come back as the Python scalars they equal
    expected = Outer(**{**original.__dict__, "ratio": 0.1, "ok": True})
    _assert_same(expected, back)
    assert isinstance(back.items, tuple) and len(back.items) == 3
    assert isinstance(back.extra[1], tuple)
    assert back.inner.a.dtype == np.float32 and back.inner.a.shape == (2, 3)
    assert back.items[2].a.shape == (0, 4)
    assert back.history["a/b"].shape == ()
    assert codec.content_hash(back) == codec.content_hash(original)


def test_arrays_are_npz_members_under_dotted_keys_and_the_rest_is_meta_json():
    encoded = codec.encode(_sample())
    assert sorted(encoded.arrays) == ["history.a%2Fb", "history.cost", "history.qp%2Eiters",
                                      "inner.a", "items.0.a", "items.1.a", "items.2.a"]
    buf = io.BytesIO()
    codec.write(encoded, buf)
    buf.seek(0)
    with np.load(buf) as npz:  # an ordinary npz: numpy reads it without the codec
        assert npz["inner.a"].shape == (2, 3)
        assert b'"__dataclass__"' in npz["__meta__"]


def test_content_hash_ignores_dict_insertion_order():
    a = Inner(np.ones(3), 1, "x")
    h1 = codec.content_hash({"cost": np.ones(2), "step": np.zeros(2), "k": {"p": 1, "q": 2}, "x": a})
    h2 = codec.content_hash({"x": a, "k": {"q": 2, "p": 1}, "step": np.zeros(2), "cost": np.ones(2)})
    assert h1 == h2


def test_content_hash_is_sensitive_to_dtype_shape_and_values():
    base = codec.content_hash(Inner(np.zeros(6, dtype=np.float64), 1, "x"))
    assert codec.content_hash(Inner(np.zeros(6, dtype=np.float32), 1, "x")) != base
    assert codec.content_hash(Inner(np.zeros((2, 3), dtype=np.float64), 1, "x")) != base
    assert codec.content_hash(Inner(np.zeros(6, dtype=np.int64), 1, "x")) != base  # same bytes
    flipped = np.zeros(6)
    flipped[3] = -0.0  # one sign bit
    assert codec.content_hash(Inner(flipped, 1, "x")) != base
    assert codec.content_hash(Inner(np.zeros(6), 2, "x")) != base
    assert codec.content_hash(Inner(np.zeros(6), 1, "x")) == base


def test_unencodable_values_are_refused_naming_the_field():
    with pytest.raises(TypeError, match=r"settings\.bad"):
        codec.encode(Outer(**{**_sample().__dict__, "settings": {"bad": {1, 2}}}))
    with pytest.raises(TypeError, match=r"inner\.a.*object"):
        codec.encode(Outer(**{**_sample().__dict__, "inner": Inner(np.array([None]), 1, "x")}))


def test_decoding_as_another_declared_type_fails():
    with pytest.raises(codec.DecodeError, match="Outer.*declares.*Inner"):
        _round_trip(_sample(), Inner)


@dataclass(frozen=True)
class SolverParams:
    max_iterations: int = 30
    tol: float = 1e-6


@dataclass(frozen=True)
class Params:
    solver: SolverParams = field(default_factory=SolverParams)
    weights: tuple = (1.0, 0.1)
    callback: object = None


def test_param_fingerprint_is_canonical_json_with_floats_by_repr():
    text = hashing.canonical_json(Params())
    assert text == ('{"callback":null,"solver":{"max_iterations":30,"tol":1e-06},'
                    '"weights":[1.0,0.1]}')
    assert hashing.fingerprint(Params()) == hashing.fingerprint(Params())
    assert hashing.fingerprint(Params(SolverParams(tol=1e-7))) != hashing.fingerprint(Params())
    assert hashing.fingerprint(np.arange(3, dtype=np.int32)) != hashing.fingerprint(np.arange(3))


def test_unhashable_param_raises_type_error_naming_the_field():
    with pytest.raises(TypeError, match=r"params\.callback.*function"):
        hashing.fingerprint(Params(callback=lambda: 0), "params")


def test_package_versions_name_the_six_packages():
    versions = hashing.package_versions()
    assert tuple(versions) == ("numpy", "pin", "proxsuite", "pybullet", "scipy", "rerun-sdk")
    assert versions["numpy"] == np.__version__


def test_store_detects_a_flipped_byte(tmp_path):
    store = ArtefactStore(tmp_path)
    value = Inner(np.arange(1000, dtype=np.float64), 1, "x")
    artefact = store.put(value)
    assert artefact == codec.content_hash(value)
    _assert_same(store.get(artefact, Inner), value)
    path = store.object_path(artefact)
    data = bytearray(path.read_bytes())
    at = data.find(value.a.tobytes()) + 4000
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(CacheCorruption, match=artefact[:12]):
        store.get(artefact, Inner)
