"""The content-addressed artefact store.

Layout under the cache root (default ``<repo>/.pipeline-cache``, or ``$PIPELINE_CACHE_DIR``)::

    objects/<content hash>.npz            one artefact (see ``codec``)
    index/<cache key>.json                cache key → artefact hash, stage, created, duration
    index/last-<experiment>-<stage>.json  what that stage last ran with in that experiment

    locks/                                see ``locks``

Every file is written atomically (``atomic``): a ``.tmp-*`` file in the same directory, flushed
and fsynced, renamed onto its name, then the directory is fsynced. A process killed mid-write
leaves only a ``.tmp-*`` file, which is never read as an entry and is removed by ``clean``.

Nothing read is trusted. An artefact's bytes are rehashed on every read (``CacheCorruption`` when
they no longer match the name, with the reason), and an artefact that is intact but holds
another type than the stage declares raises ``WrongArtefactType``. An index entry carries a
checksum of its own fields and must name the key it is filed under; one that does not, or that
does not parse, raises ``CacheCorruption`` naming what is wrong. ``clean`` holds the cache's
runs lock exclusively (``locks``), so it waits for running runs and never deletes their files.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Callable

from pipeline.engine import codec
from pipeline.engine.atomic import write_atomically
from pipeline.engine.locks import CacheLocks, exclusive
from pipeline.errors import CacheCorruption

CACHE_ENV = "PIPELINE_CACHE_DIR"
TMP_PREFIX = ".tmp-"
_HEX = re.compile(r"^[0-9a-f]{64}$")


def repo_root() -> Path:
    """The repository root: the directory holding the ``pipeline`` package."""
    return Path(__file__).resolve().parents[2]


def default_cache_root() -> Path:
    """``$PIPELINE_CACHE_DIR`` if set, else ``<repo>/.pipeline-cache``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser().resolve() if env else repo_root() / ".pipeline-cache"


class WrongArtefactType(CacheCorruption):
    """An intact artefact that is not of the type the stage declares (an index entry pointing at
    another stage's result). The artefact itself is fine; only the entry is wrong."""


@dataclass(frozen=True)
class IndexEntry:
    """One cached stage result.

    Attributes:
        cache_key: sha256 hex of the stage's name, version, params, input hashes and packages.
        artefact: content hash of the output (``objects/<artefact>.npz``).
        stage: the stage's name.
        created: when it was stored, ISO 8601 UTC.
        duration_s: the stage's wall time when it was computed [s].
    """

    cache_key: str
    artefact: str
    stage: str
    created: str
    duration_s: float

    def checksum(self) -> str:
        """sha256 hex of the entry's fields, stored beside them (``check``) to detect damage."""
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()


_ENTRY_TYPES = {"cache_key": str, "artefact": str, "stage": str, "created": str, "duration_s": (int, float)}


@dataclass(frozen=True)
class CleanReport:
    """What ``clean`` removed: counts of files and the bytes freed."""

    temp_files: int
    objects: int
    index_entries: int
    bytes_freed: int


class ArtefactStore:
    """Artefacts by content hash, and index entries by cache key, under one root directory."""

    def __init__(self, root: Path | str | None = None):
        self.root = Path(root) if root is not None else default_cache_root()
        self.objects = self.root / "objects"
        self.index = self.root / "index"
        self.locks = CacheLocks(self.root)

    # --- artefacts ------------------------------------------------------------------------------

    def object_path(self, artefact: str) -> Path:
        """Where the artefact with this content hash lives."""
        return self.objects / f"{artefact}.npz"

    def has_object(self, artefact: str) -> bool:
        """Whether the artefact file exists (without verifying it)."""
        return self.object_path(artefact).is_file()

    def put(self, value: Any) -> str:
        """Store an artefact; returns its content hash. An existing identical object is kept."""
        encoded = codec.encode(value)
        artefact = encoded.content_hash()
        path = self.object_path(artefact)
        if not path.is_file():
            write_atomically(path, lambda f: codec.write(encoded, f), prefix=TMP_PREFIX, suffix=".part")
        return artefact

    def read_encoded(self, artefact: str) -> codec.Encoded:
        """The stored encoding, verified against its hash; ``CacheCorruption`` if it does not match."""
        path = self.object_path(artefact)
        try:
            encoded = codec.read(str(path))
        except FileNotFoundError:
            raise
        except codec.DecodeError as exc:
            if not path.is_file():
                raise FileNotFoundError(path) from None
            raise CacheCorruption(f"artefact {artefact[:12]} is unreadable: {exc}") from None
        actual = encoded.content_hash()
        if actual != artefact:
            raise CacheCorruption(f"artefact {artefact[:12]} has content hash {actual[:12]}")
        return encoded

    def verify(self, artefact: str) -> None:
        """Raise ``FileNotFoundError`` or ``CacheCorruption`` unless the artefact is intact."""
        self.read_encoded(artefact)

    def get(self, artefact: str, output_type: type) -> Any:
        """The verified artefact rebuilt as ``output_type``; ``WrongArtefactType`` if it is intact
        but holds something else."""
        encoded = self.read_encoded(artefact)
        try:
            return codec.decode(encoded, output_type)
        except codec.DecodeError as exc:
            raise WrongArtefactType(f"artefact {artefact[:12]} does not decode as "
                                    f"{getattr(output_type, '__qualname__', output_type)}: {exc}") from None

    def drop_object(self, artefact: str) -> None:
        """Delete an artefact file if present."""
        self.object_path(artefact).unlink(missing_ok=True)

    # --- index ----------------------------------------------------------------------------------

    def entry_path(self, cache_key: str) -> Path:
        return self.index / f"{cache_key}.json"

    def read_entry(self, cache_key: str) -> IndexEntry | None:
        """The index entry for a cache key, None if there is none; ``CacheCorruption`` (saying why)
        if the file is there but damaged."""
        path = self.entry_path(cache_key)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise CacheCorruption(f"index entry {cache_key[:12]} is unreadable: {exc}") from None
        try:
            doc = json.loads(data.decode())
        except (UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise CacheCorruption(f"index entry {cache_key[:12]} is not JSON: {exc}") from None
        return _entry_from(doc, cache_key)

    def write_entry(self, entry: IndexEntry) -> None:
        """Record a cache key → artefact mapping (after the artefact itself is stored)."""
        _atomic_write_json(self.entry_path(entry.cache_key), {**asdict(entry), "check": entry.checksum()})

    def drop_entry(self, cache_key: str) -> None:
        """Forget a cache key."""
        self.entry_path(cache_key).unlink(missing_ok=True)

    def last_path(self, experiment: str, stage: str) -> Path:
        return self.index / f"last-{_safe(experiment)}-{_safe(stage)}.json"

    def read_last(self, experiment: str, stage: str) -> dict | None:
        """What ``stage`` last ran with in ``experiment`` (params, inputs, version, packages, code
        files), or None when there is no readable record (it only names reasons; keys decide)."""
        return _read_json(self.last_path(experiment, stage))

    def write_last(self, experiment: str, stage: str, record: dict) -> None:
        _atomic_write_json(self.last_path(experiment, stage), record)

    # --- housekeeping ---------------------------------------------------------------------------

    def temp_files(self) -> list[Path]:
        """Leftovers of interrupted writes."""
        return [p for d in (self.objects, self.index) if d.is_dir()
                for p in d.iterdir() if p.name.startswith(TMP_PREFIX)]

    def entries(self) -> list[IndexEntry]:
        """Every intact index entry."""
        return [e for e in (self._entry_or_none(p.stem) for p in self._entry_files()) if e is not None]

    def _entry_files(self) -> list[Path]:
        if not self.index.is_dir():
            return []
        return [p for p in self.index.glob("*.json") if _HEX.match(p.stem)]

    def _entry_or_none(self, cache_key: str) -> IndexEntry | None:
        try:
            return self.read_entry(cache_key)
        except CacheCorruption:
            return None

    def clean(self, everything: bool = False, waiting: Callable[[], None] | None = None) -> CleanReport:
        """Remove temp leftovers, damaged index entries, entries whose object is gone, unreferenced
        objects and the per-stage lock files. With ``everything``, remove ``objects/`` and ``index/``
        entirely. Holds the runs lock exclusively: ``waiting()`` is called first if runs hold it.
        Only files this store owns are touched, whatever the root is set to.
        """
        if not self.root.is_dir():
            return CleanReport(0, 0, 0, 0)
        with exclusive(self.locks.runs(), waiting):
            for p in self.locks.stage_lock_files():
                p.unlink(missing_ok=True)
            if everything:
                return self._wipe()
            freed = 0
            temps = self.temp_files()
            for p in temps:
                freed += _size(p)
                p.unlink(missing_ok=True)
            dropped = 0
            entries = []
            for p in self._entry_files():
                entry = self._entry_or_none(p.stem)
                if entry is None or not self.has_object(entry.artefact):
                    freed += _size(p)
                    p.unlink(missing_ok=True)
                    dropped += 1
                else:
                    entries.append(entry)
            referenced = {e.artefact for e in entries}
            removed = 0
            if self.objects.is_dir():
                for p in self.objects.glob("*.npz"):
                    if p.stem not in referenced:
                        freed += _size(p)
                        p.unlink(missing_ok=True)
                        removed += 1
            return CleanReport(temp_files=len(temps), objects=removed, index_entries=dropped,
                               bytes_freed=freed)

    def _wipe(self) -> CleanReport:
        counts = [0, 0, 0, 0]
        for d, slot in ((self.objects, 1), (self.index, 2)):
            if d.is_dir():
                for p in d.iterdir():
                    counts[0 if p.name.startswith(TMP_PREFIX) else slot] += 1
                    counts[3] += _size(p)
                shutil.rmtree(d)
        return CleanReport(*counts)


def _entry_from(doc: Any, cache_key: str) -> IndexEntry:
    """An ``IndexEntry`` from its JSON, checked field by field and against its checksum."""
    where = f"index entry {cache_key[:12]}"
    if not isinstance(doc, dict):
        raise CacheCorruption(f"{where} is not a JSON object")
    expected = set(_ENTRY_TYPES) | {"check"}
    if set(doc) != expected:
        raise CacheCorruption(f"{where} has fields {sorted(doc)}, expected {sorted(expected)}")
    for name, kind in _ENTRY_TYPES.items():
        value = doc[name]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise CacheCorruption(f"{where}: field {name} is {value!r}")
    if not isinstance(doc["duration_s"], (int, float)) or not math.isfinite(doc["duration_s"]):
        raise CacheCorruption(f"{where}: field duration_s is {doc['duration_s']!r}")
    entry = IndexEntry(**{f.name: doc[f.name] for f in fields(IndexEntry)})
    if doc["check"] != entry.checksum():
        raise CacheCorruption(f"{where} does not match its checksum (edited or damaged)")
    if entry.cache_key != cache_key:
        raise CacheCorruption(f"{where} is filed under another key: it records {entry.cache_key[:12]}")
    if not _HEX.match(entry.artefact):
        raise CacheCorruption(f"{where}: artefact {entry.artefact!r} is not a content hash")
    return entry


def _atomic_write_json(path: Path, data: dict) -> None:
    text = json.dumps(data, sort_keys=True, indent=1, ensure_ascii=False).encode()
    write_atomically(path, lambda f: f.write(text), prefix=TMP_PREFIX, suffix=".part")


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):  # missing, unreadable, not UTF-8, not JSON
        return None
    return data if isinstance(data, dict) else None


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _size(p: Path) -> int:
    try:
        if p.is_dir():
            return sum(q.stat().st_size for q in p.rglob("*") if q.is_file())
        return p.stat().st_size
    except OSError:
        return 0


def utc_now() -> str:
    """Now, ISO 8601 UTC to the second."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
