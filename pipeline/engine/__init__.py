"""Staged, content-addressed, cached execution: the make-like core, which knows no stages of its own.

Modules, and the names a user imports from them (``Stage``, ``StageContext``, ``Progress`` and
``FileManifest`` also from here):

- ``stage``    what a stage is: ``Stage``, ``StageContext``, ``Progress``, ``FileManifest``
- ``runner``   run an experiment's stages in order, recomputing only what is stale: ``run``, ``status``, ``plan``
- ``store``    the content-addressed, verified artefact store: ``ArtefactStore``
- ``codec``    one artefact ↔ one ``.npz`` file, and its content hash: ``encode``, ``decode``, ``content_hash``
- ``hashing``  canonical fingerprints of params and arrays: ``fingerprint``, ``file_sha256``
- ``source``   the source code a stage runs, as file hashes in its cache key: ``code_digest``
- ``atomic``   atomic file writes: ``write_atomically``, ``write_bytes_atomically``
- ``locks``    the cache's file locks (runs, keys, reports): ``CacheLocks``
- ``faults``   fault injection for the reliability tests (``$PIPELINE_FAULT``): ``before_rename``
"""
from pipeline.engine.stage import FileManifest, Progress, Stage, StageContext

__all__ = ["FileManifest", "Progress", "Stage", "StageContext"]
