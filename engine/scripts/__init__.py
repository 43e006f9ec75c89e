"""Scripts: the Script base class and the components that hold script instances."""

from engine.scripts.base import Script, Scripts, attach

__all__ = ["Script", "Scripts", "attach"]
