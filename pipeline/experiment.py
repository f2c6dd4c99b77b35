"""Experiments: TOML files that give every stage its parameters.

``assets/experiments/<name>.toml`` holds ``description = "..."``, optionally
``pipeline = "<name>"`` (which stage chain runs it, ``stages.PIPELINES``; default
``"tapdance"``), optionally ``extends = "<other experiment>"`` (deep-merged; the child wins;
arrays are replaced, not concatenated) and one table per stage of its pipeline (``[optimise]``,
``[optimise.solver]`` for nested params).
A missing table means that stage's defaults. Every key is checked against the params dataclass's
field annotations; errors name the file, the table and the key.

The stage chains are the application's registry, ``stages.PIPELINES`` (``pipelines()``), read
here lazily so that ``stages`` may import this module; the engine never reads it: a loaded
``Experiment`` carries its stages, and the caller hands them to the runner.
"""
from __future__ import annotations

import dataclasses
import difflib
import importlib
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from pipeline.engine.stage import Stage
from pipeline.errors import ParamError, PipelineError, UnknownNameError

TOP_LEVEL_KEYS = ("description", "extends", "pipeline")
DEFAULT_PIPELINE = "tapdance"
REGISTRY_MODULE = "stages"
"""The module whose ``PIPELINES`` (chain name → stages) is the application's registry."""


def pipelines() -> Mapping[str, tuple[Stage, ...]]:
    """The application's stage chains, ``stages.PIPELINES``."""
    try:
        return importlib.import_module(REGISTRY_MODULE).PIPELINES
    except (ImportError, AttributeError) as exc:
        raise PipelineError(f"the stage registry {REGISTRY_MODULE}.PIPELINES cannot be loaded: {exc}") from None


def registry(pipeline: str | None = None) -> tuple[Stage, ...]:
    """The stages of chain ``pipeline`` (default ``DEFAULT_PIPELINE``)."""
    table = pipelines()
    name = DEFAULT_PIPELINE if pipeline is None else pipeline
    if name not in table:
        raise UnknownNameError("pipeline", name, list(table))
    return tuple(table[name])


def pipeline_names() -> tuple[str, ...]:
    """The names of the stage chains experiments can choose (``pipeline = "…"``)."""
    return tuple(pipelines())


def experiments_dir() -> Path:
    """``<repo>/assets/experiments``."""
    return Path(__file__).resolve().parent.parent / "assets" / "experiments"


@dataclass(frozen=True)
class Experiment:
    """A loaded experiment.

    Attributes:
        name: the file's stem (``tapdance-small``).
        description: one line saying what it is for.
        path: the TOML file it came from.
        params: stage name → that stage's validated params instance (defaults where no table).
        extends: the chain of experiments it inherits from, nearest first.
        pipeline: the name of the stage chain that runs it (``stages.PIPELINES``).
        stages: the stages that validated the params and run it (what the runner is handed).
    """

    name: str
    description: str
    path: Path
    params: dict
    extends: tuple = ()
    pipeline: str = DEFAULT_PIPELINE
    stages: tuple = field(default=(), repr=False, compare=False)


def list_experiments(directory: Path | None = None) -> tuple[str, ...]:
    """Names of the experiments in ``directory`` (default ``experiments_dir()``), sorted."""
    d = Path(directory) if directory is not None else experiments_dir()
    return tuple(sorted(p.stem for p in d.glob("*.toml"))) if d.is_dir() else ()


def load_experiment(name_or_path: str | Path, stages: Sequence[Stage] | None = None,
                    directory: Path | None = None) -> Experiment:
    """Load and validate an experiment by name (in ``directory``) or by path to a ``.toml`` file.

    Without ``stages`` the experiment's own ``pipeline`` key picks them (``registry``).
    Raises ``UnknownNameError`` for an unknown experiment (listing the available ones) and
    ``ParamError`` naming file, table and key for anything that does not fit the stages' params
    (an unknown pipeline included).
    """
    path = _locate(name_or_path, directory)
    pipeline = pipeline_of(path)
    stages = _default_stages(pipeline, path) if stages is None else tuple(stages)
    by_name = {s.name: s for s in stages}
    chain: list[Path] = []
    merged = _load_chain(path, by_name, chain)
    description = merged.get("description", "")
    params = {}
    for stage in stages:
        table = merged.get(stage.name, {})
        params[stage.name] = _build(stage.params, table, path, stage.name, chain)
    return Experiment(name=path.stem, description=description, path=path, params=params,
                      extends=tuple(p.stem for p in chain[1:]), pipeline=pipeline, stages=stages)


def pipeline_of(path: Path) -> str:
    """The ``pipeline`` key of an experiment file, or of the nearest file it extends that has one
    (default ``DEFAULT_PIPELINE``). Only the top-level keys are read here."""
    seen: list[Path] = []
    while path not in seen:
        seen.append(path)
        try:
            with path.open("rb") as f:
                data = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ParamError(f"{path}: not valid TOML: {exc}") from None
        value = data.get("pipeline")
        if value is not None:
            if not isinstance(value, str):
                raise ParamError(f"{path}: top-level key 'pipeline' must be a string, got {_show(value)}")
            return value
        parent = data.get("extends")
        if not isinstance(parent, str):
            break
        try:
            path = _locate(parent, path.parent)
        except UnknownNameError:
            break  # _load_chain reports it, with the file
    return DEFAULT_PIPELINE


def _default_stages(pipeline: str, path: Path) -> tuple[Stage, ...]:
    try:
        return registry(pipeline)
    except UnknownNameError:
        raise ParamError(f"{path}: top-level key 'pipeline': unknown pipeline {pipeline!r}; valid "
                         f"choices: {', '.join(pipeline_names())}") from None


def _locate(name_or_path: str | Path, directory: Path | None) -> Path:
    d = Path(directory) if directory is not None else experiments_dir()
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or "\\" in text:
        p = Path(text)
        if p.is_file():
            return p.resolve()
        raise UnknownNameError("experiment file", text, [str(q) for q in sorted(d.glob("*.toml"))])
    p = d / f"{text}.toml"
    if p.is_file():
        return p.resolve()
    raise UnknownNameError("experiment", text, list_experiments(d))


def _load_chain(path: Path, by_name: dict, chain: list[Path]) -> dict:
    """Read ``path`` and what it extends (recursively), validate each file's keys, deep-merge."""
    if path in chain:
        cycle = " → ".join(p.stem for p in chain + [path])
        raise ParamError(f"{chain[0]}: 'extends' forms a cycle: {cycle}")
    chain.append(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{path}: not valid TOML: {exc}") from None
    _check_keys(data, path, by_name)
    parent = data.get("extends")
    if parent is None:
        return data
    try:
        base_path = _locate(parent, path.parent)
    except UnknownNameError as exc:
        close = difflib.get_close_matches(str(parent), list(exc.choices), n=3)
        hint = (f"did you mean {' or '.join(repr(c) for c in close)}? " if close else "")
        raise ParamError(f"{path}: extends {parent!r}, which is not an experiment; {hint}"
                         f"({len(exc.choices)} experiments in {base_dir_name(path)}: `pipeline list`)") from None
    base = _load_chain(base_path, by_name, chain)
    merged = _deep_merge(base, data)
    merged.pop("extends", None)
    return merged


def base_dir_name(path: Path) -> str:
    """The folder an experiment file's ``extends`` is looked up in, relative when it can be."""
    try:
        return str(path.parent.relative_to(Path.cwd()))
    except ValueError:
        return path.parent.name


def _deep_merge(base: dict, child: dict) -> dict:
    out = dict(base)
    for k, v in child.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def _check_keys(data: dict, path: Path, by_name: dict) -> None:
    """Every top-level key is known and every table's keys are fields (recursively)."""
    for key, value in data.items():
        if key in TOP_LEVEL_KEYS:
            if not isinstance(value, str):
                raise ParamError(f"{path}: top-level key {key!r} must be a string, got {_show(value)}")
            continue
        if key not in by_name:
            kind = "table" if isinstance(value, dict) else "top-level key"
            owners = [name for name, stage in by_name.items()
                      if key in {f.name for f in dataclasses.fields(stage.params) if f.init}]
            close = difflib.get_close_matches(key, list(by_name) + list(TOP_LEVEL_KEYS), n=1)
            hint = (f" ('{key}' is a key of table [{owners[0]}]: write it under [{owners[0]}])"
                    if owners and kind == "top-level key" else
                    f" (did you mean {close[0]!r}?)" if close else "")
            raise ParamError(f"{path}: unknown {kind} [{key}]; valid tables: "
                             f"{', '.join(by_name)}; valid top-level keys: {', '.join(TOP_LEVEL_KEYS)}{hint}")
        if not isinstance(value, dict):
            raise ParamError(f"{path}: [{key}] must be a table of params, got {_show(value)}")
        _check_table(by_name[key].params, value, path, key)


def _check_table(cls: type, table: dict, path: Path, where: str) -> None:
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key, value in table.items():
        if key not in fields:
            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ParamError(f"{path}: table [{where}]: unknown key {key!r}; valid keys: "
                             f"{', '.join(fields) or '(none)'}{hint}")
        nested = _dataclass_in(hints[key])
        if nested is not None and isinstance(value, dict):
            _check_table(nested, value, path, f"{where}.{key}")


def _build(cls: type, table: dict, path: Path, where: str, chain: list[Path]) -> Any:
    """Instantiate params ``cls`` from a merged table, converting and type-checking each value."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.init and f.name in table:
            kwargs[f.name] = _convert(table[f.name], hints[f.name], path, where, f.name, chain)
    try:
        return cls(**kwargs)
    except (ParamError, UnknownNameError, ValueError, TypeError) as exc:
        raise ParamError(f"{_origin(path, chain)}: table [{where}]: {exc}") from None


def _convert(value: Any, annotation: Any, path: Path, table: str, key: str, chain: list[Path]) -> Any:
    def bad(expected: str) -> ParamError:
        return ParamError(f"{_origin(path, chain)}: table [{table}]: key {key!r} must be {expected}, "
                          f"got {_show(value)}")

    if annotation is Any:
        return _freeze(value)
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, path, table, key, chain)
            except ParamError:
                pass
        raise bad(" or ".join(_name(a) for a in args if a is not type(None)))
    if origin is typing.Literal:
        if any(type(value) is type(a) and value == a for a in args):
            return value
        raise bad(f"one of {', '.join(repr(a) for a in args)}")
    nested = _dataclass_in(annotation)
    if nested is not None and origin is None:
        if not isinstance(value, dict):
            raise bad(f"a table of {nested.__name__} params")
        return _build(nested, value, path, f"{table}.{key}", chain)
    if annotation is bool:
        if isinstance(value, bool):
            return value
        raise bad("true or false")
    if annotation is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise bad("an integer")
    if annotation is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise bad("a number")
    if annotation is str:
        if isinstance(value, str):
            return value
        raise bad("a string")
    if annotation is tuple or origin is tuple:
        if not isinstance(value, list):
            raise bad("an array")
        if not args:
            return _freeze(value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], path, table, f"{key}[{i}]", chain) for i, v in enumerate(value))
        if len(value) != len(args):
            raise bad(f"an array of {len(args)} items")
        return tuple(_convert(v, a, path, table, f"{key}[{i}]", chain) for i, (v, a) in enumerate(zip(value, args)))
    if annotation is dict or origin is dict:
        if not isinstance(value, dict):
            raise bad("a table")
        return value
    if annotation is list or origin is list:
        if not isinstance(value, list):
            raise bad("an array")
        return value
    raise bad(f"a {_name(annotation)} (an annotation experiment files cannot express)")


def _dataclass_in(annotation: Any) -> type | None:
    if isinstance(annotation, type) and dataclasses.is_dataclass(annotation):
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for a in typing.get_args(annotation):
            if isinstance(a, type) and dataclasses.is_dataclass(a):
                return a
    return None


def _freeze(value: Any) -> Any:
    return tuple(_freeze(v) for v in value) if isinstance(value, list) else value


def _origin(path: Path, chain: list[Path]) -> str:
    if len(chain) > 1:
        return f"{path} (extends {' → '.join(p.stem for p in chain[1:])})"
    return str(path)


def _name(annotation: Any) -> str:
    return getattr(annotation, "__name__", str(annotation))


def _show(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"
