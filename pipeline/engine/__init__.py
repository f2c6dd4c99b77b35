"""Staged, content-addressed, cached execution."""
from pipeline.engine.stage import FileManifest, Progress, Stage, StageContext

__all__ = ["FileManifest", "Progress", "Stage", "StageContext"]
