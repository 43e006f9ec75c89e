"""Scripts: the Script base class, the registry that finds scripts by id, and attaching them to a scene.

- :class:`Script` (base.py): subclass it; parameters are annotated class attributes with defaults.
- :func:`attach` puts Script instances on an entity; :func:`attach_scene_scripts` (scene.py) does
  it for every prim of a loaded scene that names scripts (``engine:scripts``).
- :class:`Registry` (registry.py): ids from the scene's ``scripts/`` folder, installed packages
  (entry-point group ``speculum.scripts``) and the built-ins (builtins.py: FlyCamera, Orbit, Rotator).
- trust.py: whether a scene folder's own scripts may run. Trust is not a sandbox.

See docs/scripts.md.
"""

from engine.scripts.base import Script, Scripts, attach, parameters
from engine.scripts.params import Param
from engine.scripts.registry import ENTRY_POINT_GROUP, Registry, ScriptInfo
from engine.scripts.scene import ScriptReport, attach_scene_scripts, plan_scene_scripts

__all__ = [
    "ENTRY_POINT_GROUP",
    "Param",
    "Registry",
    "Script",
    "ScriptInfo",
    "ScriptReport",
    "Scripts",
    "attach",
    "attach_scene_scripts",
    "parameters",
    "plan_scene_scripts",
]
