"""USD stage -> entities: :func:`load_scene` (engine/scene/load.py) and its helpers."""

from engine.scene.load import LoadedScene, SceneError, load_scene

__all__ = ["LoadedScene", "SceneError", "load_scene"]
