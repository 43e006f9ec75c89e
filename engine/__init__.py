"""Speculum: a data-driven ECS engine whose scenes are USD files, with a deferred PBR renderer."""

from engine.app import App
from engine.scripts.base import Script
from engine.world import World

__all__ = ["App", "Script", "World"]
