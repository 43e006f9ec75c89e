"""Example Speculum scripts: Bobbing (moves up and down) and ColorCycle (cycles a material's colour).

Each is registered in pyproject.toml under the entry-point group ``speculum.scripts``; a USD scene
names them by that id (``custom string[] engine:scripts = ["Bobbing"]``).
"""

from speculum_example_plugin.bobbing import Bobbing
from speculum_example_plugin.color_cycle import ColorCycle

__all__ = ["Bobbing", "ColorCycle"]
