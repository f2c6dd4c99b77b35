"""Experiments: TOML files that give every stage its parameters.

``assets/experiments/<name>.toml`` holds ``description = "..."``, optionally
``pipeline = "<name>"`` (which stage chain runs it, ``stages.PIPELINES``; default
``"tapdance"``), optionally ``extends = "<other experiment>"`` (deep-merged; the child wins;
arrays are replaced, not concatenated) and one table per stage of its pipeline (``[optimise]``,
``[optimise.solver]`` for nested params).
A missing table means that stage's defaults. Each stage's merged table is validated once, by its
params' schema (``pipeline.params``: pydantic, strict types, the value rules in the annotations);
errors name the file that set the key, the table, the key, the rule and the value, and an unknown
key or table the nearest valid one.

The stage chains are the application's registry, ``stages.PIPELINES`` (``pipelines()``), read
here lazily so that ``stages`` may import this module; the engine never reads it: a loaded
``Experiment`` carries its stages, and the caller hands them to the runner.
"""
from __future__ import annotations

import difflib
import importlib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from pipeline.engine.stage import Stage
from pipeline.errors import InvalidParams, ParamError, PipelineError, UnknownNameError
from pipeline.params import from_table
from pipeline.params.issues import init_fields, params_class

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
    files: list[tuple[Path, dict]] = []
    merged = _load_chain(path, by_name, chain, files)
    description = merged.get("description", "")
    params = {}
    for stage in stages:
        table = merged.get(stage.name, {})
        params[stage.name] = _build(stage, table, path, chain, files)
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


def _load_chain(path: Path, by_name: dict, chain: list[Path], files: list[tuple[Path, dict]]) -> dict:
    """Read ``path`` and what it extends (recursively), check each file's top-level keys, deep-merge.
    ``files`` gets each file's own data, nearest first."""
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
    files.append((path, data))
    parent = data.get("extends")
    if parent is None:
        return data
    try:
        base_path = _locate(parent, path.parent)
    except UnknownNameError as exc:
        close = difflib.get_close_matches(str(parent), [c for c in exc.choices if c != path.stem], n=3)
        hint = (f"did you mean {' or '.join(repr(c) for c in close)}? " if close else "")
        raise ParamError(f"{path}: extends {parent!r}, which is not an experiment; {hint}"
                         f"({len(exc.choices)} experiments in {base_dir_name(path)}: `pipeline list`)") from None
    base = _load_chain(base_path, by_name, chain, files)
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
    """Every top-level key is known and each stage's entry is a table (its keys are the params
    schema's to check, ``_build``)."""
    for key, value in data.items():
        if key in TOP_LEVEL_KEYS:
            if not isinstance(value, str):
                raise ParamError(f"{path}: top-level key {key!r} must be a string, got {_show(value)}")
            continue
        if key not in by_name:
            kind = "table" if isinstance(value, dict) else "top-level key"
            owners = [t for name, stage in by_name.items() for t in _tables_with(stage.params, key, name)]
            close = difflib.get_close_matches(key, list(by_name) + list(TOP_LEVEL_KEYS), n=1)
            tables = " or ".join(f"[{t}]" for t in owners)
            hint = (f" ('{key}' is a key of table {tables}: it belongs in {tables})"
                    if owners and kind == "top-level key" else
                    f" (did you mean {close[0]!r}?)" if close else "")
            raise ParamError(f"{path}: unknown {kind} [{key}]; valid tables: "
                             f"{', '.join(by_name)}; valid top-level keys: {', '.join(TOP_LEVEL_KEYS)}{hint}")
        if not isinstance(value, dict):
            raise ParamError(f"{path}: [{key}] must be a table of params, got {_show(value)}")


def _tables_with(params: type, key: str, table: str) -> list[str]:
    """The tables of ``params`` (``table`` and its nested ones, ``optimise.thesis_ch5``) that have ``key``."""
    fields = init_fields(params)
    found = [table] if key in fields else []
    for name, annotation in fields.items():
        nested = params_class(annotation)
        if nested is not None:
            found += _tables_with(nested, key, f"{table}.{name}")
    return found


def _build(stage: Stage, table: dict, path: Path, chain: list[Path], files: list[tuple[Path, dict]]) -> Any:
    """The stage's params from its merged table, validated once by their schema (``pipeline.params``).

    Each issue names the file that set the offending key (the nearest in the ``extends`` chain);
    one about the table as a whole names the experiment and its chain."""
    try:
        return from_table(stage.params, stage.name, table)
    except InvalidParams as exc:
        raise ParamError("\n".join(issue.in_file(_setter(files, stage.name, issue.path) or _origin(path, chain))
                                   for issue in exc.issues)) from None
    except (ParamError, UnknownNameError, ValueError, TypeError) as exc:
        raise ParamError(f"{_origin(path, chain)}: table [{stage.name}]: {exc}") from None


def _setter(files: list[tuple[Path, dict]], table: str, key_path: tuple) -> str | None:
    """The nearest file of the chain that sets ``[table]`` ``key_path`` (None for an empty path
    or a key no file sets)."""
    names = [k for k in key_path if isinstance(k, str)]
    if not names:
        return None
    for file, data in files:
        value: Any = data.get(table)
        for k in names:
            if not isinstance(value, dict) or k not in value:
                break
            value = value[k]
        else:
            return str(file)
    return None


def _origin(path: Path, chain: list[Path]) -> str:
    if len(chain) > 1:
        return f"{path} (extends {' → '.join(p.stem for p in chain[1:])})"
    return str(path)


def _show(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"
