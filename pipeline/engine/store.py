"""The content-addressed artefact store.

Layout under the cache root (default ``<repo>/.pipeline-cache``, or ``$PIPELINE_CACHE_DIR``)::

    objects/<content hash>.npz            one artefact (see ``codec``)
    index/<cache key>.json                cache key → artefact hash, stage, created, duration
    index/last-<experiment>-<stage>.json  what that stage last ran with in that experiment

Every file is written atomically: a ``.tmp-*`` file in the same directory, flushed and fsynced,
``os.replace``d onto its name, then the directory is fsynced. A process killed mid-write leaves
only a ``.tmp-*`` file, which is never read as an entry and is removed by ``clean``. Nothing is
locked, so nothing can be left locked. Reads recompute the content hash and raise
``CacheCorruption`` when the bytes on disk no longer match the name.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import IO, Any, Callable

from pipeline.engine import codec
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
            _atomic_write(path, lambda f: codec.write(encoded, f))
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
        """The verified artefact rebuilt as ``output_type``."""
        encoded = self.read_encoded(artefact)
        try:
            return codec.decode(encoded, output_type)
        except (codec.DecodeError, TypeError) as exc:
            raise CacheCorruption(f"artefact {artefact[:12]} does not decode as "
                                  f"{output_type.__qualname__}: {exc}") from None

    def drop_object(self, artefact: str) -> None:
        """Delete an artefact file if present."""
        self.object_path(artefact).unlink(missing_ok=True)

    # --- index ----------------------------------------------------------------------------------

    def entry_path(self, cache_key: str) -> Path:
        return self.index / f"{cache_key}.json"

    def read_entry(self, cache_key: str) -> IndexEntry | None:
        """The index entry for a cache key, or None (missing or unreadable entries count as none)."""
        data = _read_json(self.entry_path(cache_key))
        try:
            return IndexEntry(**data) if data is not None else None
        except TypeError:
            return None

    def write_entry(self, entry: IndexEntry) -> None:
        """Record a cache key → artefact mapping (after the artefact itself is stored)."""
        _atomic_write_json(self.entry_path(entry.cache_key), asdict(entry))

    def drop_entry(self, cache_key: str) -> None:
        """Forget a cache key."""
        self.entry_path(cache_key).unlink(missing_ok=True)

    def last_path(self, experiment: str, stage: str) -> Path:
        return self.index / f"last-{_safe(experiment)}-{_safe(stage)}.json"

    def read_last(self, experiment: str, stage: str) -> dict | None:
        """What ``stage`` last ran with in ``experiment`` (params, inputs, version, packages), or None."""
        return _read_json(self.last_path(experiment, stage))

    def write_last(self, experiment: str, stage: str, record: dict) -> None:
        _atomic_write_json(self.last_path(experiment, stage), record)

    # --- housekeeping ---------------------------------------------------------------------------

    def temp_files(self) -> list[Path]:
        """Leftovers of interrupted writes."""
        return [p for d in (self.objects, self.index) if d.is_dir()
                for p in d.iterdir() if p.name.startswith(TMP_PREFIX)]

    def entries(self) -> list[IndexEntry]:
        """Every readable index entry."""
        if not self.index.is_dir():
            return []
        out = []
        for p in self.index.glob("*.json"):
            if _HEX.match(p.stem):
                entry = self.read_entry(p.stem)
                if entry is not None:
                    out.append(entry)
        return out

    def clean(self, everything: bool = False) -> CleanReport:
        """Remove temp leftovers, index entries whose object is gone and unreferenced objects.

        With ``everything``, remove ``objects/`` and ``index/`` entirely (and the root if then empty).
        Only files this store owns are touched, whatever the root is set to.
        """
        if everything:
            counts = [0, 0, 0, 0]
            for d, slot in ((self.objects, 1), (self.index, 2)):
                if d.is_dir():
                    for p in d.iterdir():
                        counts[0 if p.name.startswith(TMP_PREFIX) else slot] += 1
                        counts[3] += _size(p)
                    shutil.rmtree(d)
            try:
                self.root.rmdir()
            except OSError:
                pass
            return CleanReport(*counts)
        freed = 0
        temps = self.temp_files()
        for p in temps:
            freed += _size(p)
            p.unlink(missing_ok=True)
        entries = self.entries()
        dangling = [e for e in entries if not self.has_object(e.artefact)]
        for e in dangling:
            freed += _size(self.entry_path(e.cache_key))
            self.drop_entry(e.cache_key)
        referenced = {e.artefact for e in entries}
        removed = 0
        if self.objects.is_dir():
            for p in self.objects.glob("*.npz"):
                if p.stem not in referenced:
                    freed += _size(p)
                    p.unlink(missing_ok=True)
                    removed += 1
        return CleanReport(temp_files=len(temps), objects=removed, index_entries=len(dangling),
                           bytes_freed=freed)


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write via a temp file in the same directory, fsync, rename, fsync the directory."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it owner-only
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _atomic_write_json(path: Path, data: dict) -> None:
    text = json.dumps(data, sort_keys=True, indent=1, ensure_ascii=False).encode()
    _atomic_write(path, lambda f: f.write(text))


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # platforms without directory handles
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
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
