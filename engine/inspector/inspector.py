"""The Inspector: what the player's overlay knows and does -- selection, picking, edits, drawing.

The player (engine/player.py) makes one when the overlay first shows (Tab), forwards its window's
events to it (:meth:`on_key` ... :meth:`on_scroll`: what ImGui keeps does not reach the scripts),
calls :meth:`before_step` before each frame (a click in the view picks there) and presents
:meth:`compose`'s framebuffer instead of the renderer's output while the overlay shows. The overlay
is drawn after tone mapping, into a copy of the output (:attr:`composite`): the renderer's own
output -- what screenshots read -- never holds it, unless the player is asked for it
(``--overlay-in-screenshot``, :meth:`read_composite`).

Keys while the overlay shows (and no text field is being typed in): Tab hides it, Ctrl+Z undoes
the last edit, Ctrl+S saves the overrides; a left click (press and release within
:data:`CLICK_SLOP` pixels) in the view selects the entity under the cursor, or nothing.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import glfw
import moderngl
import numpy as np

from engine.inspector.logview import LogBuffer
from engine.inspector.overrides import Overrides, OverridesError
from engine.inspector.picking import Picker
from engine.settings import SettingError

if TYPE_CHECKING:
    from engine.app import App
    from engine.render.renderer import Renderer
    from engine.scene.load import LoadedScene
    from engine.scene.reconcile import SceneReloader

log = logging.getLogger(__name__)

#: Pixels the cursor may move between press and release for a click to pick.
CLICK_SLOP = 4.0


class Inspector:
    """The overlay of one player: `app` (its world and timings), `renderer`, the scene `loaded` and
    the `reloader` that keeps the world in step with the stage."""

    def __init__(self, app: App, renderer: Renderer, loaded: LoadedScene, reloader: SceneReloader) -> None:
        from engine.inspector.overlay import Overlay

        self.app = app
        self.renderer = renderer
        self.ctx: moderngl.Context = renderer.ctx
        self.loaded = loaded
        self.catalog = loaded.catalog
        self.catalog_types = set(self.catalog)
        self.overrides = Overrides(loaded, reloader, self.catalog)
        self.picker = Picker(renderer)
        self.log = LogBuffer()
        self.log.install()
        self.overlay = Overlay(self)
        self.visible = False
        #: The selected entity's prim path, or None.
        self.selected: str | None = None
        #: The Scene panel should scroll to the selection (it was picked in the view).
        self.reveal = False
        #: Something changed that the next frames must show (an edit, input ImGui kept).
        self.changed = False
        #: Events the overlay received since the last frame (they wake the on-demand player).
        self.events = 0
        self._press: tuple[float, float] | None = None
        self._clicks: list[tuple[float, float]] = []
        self._cursor = (0.0, 0.0)
        self._composite: moderngl.Texture | None = None
        self._composite_fbo: moderngl.Framebuffer | None = None

    @property
    def world(self) -> Any:
        return self.app.world

    # -- input (forwarded by the player's window) ----------------------------------------------

    def on_key(self, key: int, action: int, mods: int) -> bool:
        """Returns whether the overlay keeps the key (a text field is being typed in)."""
        if not self.visible:
            return False
        self.events += 1
        kept = self.overlay.on_key(key, action)
        if kept or action != glfw.PRESS:
            return kept
        control = bool(mods & glfw.MOD_CONTROL)
        if control and key == glfw.KEY_Z:
            self.undo()
            return True
        if control and key == glfw.KEY_S:
            self.save()
            return True
        return False

    def on_char(self, codepoint: int) -> None:
        if self.visible:
            self.events += 1
            self.overlay.on_char(codepoint)

    def on_cursor(self, x: float, y: float) -> None:
        """The cursor at (x, y) framebuffer pixels from the top-left corner."""
        self._cursor = (x, y)
        if self.visible:
            self.events += 1
            self.overlay.on_cursor(x, y)

    def on_button(self, button: int, action: int) -> bool:
        """Returns whether the overlay keeps the button (the cursor is over a panel, or picks)."""
        if not self.visible:
            return False
        self.events += 1
        down = action == glfw.PRESS
        over_panel = self.overlay.wants_mouse
        kept = self.overlay.on_button(button, down) or over_panel
        if button == glfw.MOUSE_BUTTON_LEFT and not over_panel:
            if down:
                self._press = self._cursor
            elif self._press is not None:
                dx, dy = self._cursor[0] - self._press[0], self._cursor[1] - self._press[1]
                if dx * dx + dy * dy <= CLICK_SLOP * CLICK_SLOP:
                    self._clicks.append(self._cursor)
                self._press = None
        return kept

    def on_scroll(self, dx: float, dy: float) -> bool:
        if not self.visible:
            return False
        self.events += 1
        return self.overlay.on_scroll(dx, dy)

    def wants_frame(self) -> bool:
        """Whether the overlay has something to show (input came, an edit was made)."""
        return self.visible and (self.events > 0 or self.changed or bool(self._clicks))

    # -- state --------------------------------------------------------------------------------

    def toggle(self) -> bool:
        self.visible = not self.visible
        self.changed = True
        log.info("inspector %s", "shown" if self.visible else "hidden")
        return self.visible

    def select(self, path: str | None) -> None:
        if path != self.selected:
            self.selected = path
            self.changed = True
            log.info("selected: %s", path or "nothing")

    def click(self, x: float, y: float) -> str | None:
        """Select the entity drawn at framebuffer pixel (x, y) of the last frame (nothing on the
        background); returns its prim path."""
        frame = getattr(self.app.render, "last_frame", None)
        if frame is None:
            return None
        entity = self.picker.pick(self.world, frame, int(x), int(y))
        path = self.world.path_of(entity) if entity is not None and entity in self.world else None
        self.select(path)
        self.reveal = path is not None
        return path

    def before_step(self) -> None:
        """Act on the clicks since the last frame (picking reads the last frame drawn)."""
        clicks, self._clicks = self._clicks, []
        for x, y in clicks:
            self.click(x, y)

    def is_visible(self, path: str) -> bool:
        from pxr import UsdGeom

        prim = self.overrides.stage.GetPrimAtPath(path)
        if not prim or not prim.IsA(UsdGeom.Imageable):
            return True
        return bool(UsdGeom.Imageable(prim).GetVisibilityAttr().Get() != UsdGeom.Tokens.invisible)

    # -- edits ----------------------------------------------------------------------------------

    def edit(self, do: Callable[[], Any], what: str) -> bool:
        """Run the edit `do` (an Overrides call); returns whether it was made. A refused edit is
        said on the status line with its reason."""
        try:
            do()
        except (SettingError, OverridesError) as error:
            self.overlay._say(f"refused: {error}", error=True)
            return False
        self.changed = True
        self.overlay.status, self.overlay.status_error = f"edited {what}", False
        return True

    def set_setting(self, camera_path: str, settings: Any, name: str, value: Any, *,
                    coalesce: bool = False) -> bool:
        """Set field `name` of the camera's `settings` (kept in USD when the camera is a prim of the
        stage; otherwise on the component only). A value breaking the rule is refused, with it."""
        if self.overrides.stage.GetPrimAtPath(camera_path):
            return self.edit(lambda: self.overrides.set_setting(camera_path, settings, name, value,
                                                                coalesce=coalesce), f"{type(settings).key}.{name}")
        try:
            self.overrides.check_setting(settings, name, value)
        except SettingError as error:
            self.overlay._say(f"refused: {error}", error=True)
            return False
        setattr(settings, name, value)
        self.changed = True
        self.overlay._say(f"{type(settings).key}.{name} set (the camera is not in the scene: not kept)")
        return True

    def set_visible(self, path: str, visible: bool) -> bool:
        return self.edit(lambda: self.overrides.set_visible(path, visible), path)

    def undo(self) -> str | None:
        label = self.overrides.undo()
        self.changed = True
        self.overlay._say(f"undone: {label}" if label else "nothing to undo")
        return label

    def save(self) -> Path | None:
        """Save the overrides (`<scene>.overrides.usda`); None (the status line says why) when the
        file cannot be written."""
        try:
            path = self.overrides.save()
        except OverridesError as error:
            self.overlay._say(f"not saved: {error}", error=True)
            return None
        self.changed = True
        self.overlay._say(f"saved {path.name}")
        return path

    # -- drawing --------------------------------------------------------------------------------

    def compose(self, source: moderngl.Framebuffer, dt: float) -> moderngl.Framebuffer:
        """The frame to present: `source` (the renderer's output) with the selection's outline and
        the panels drawn over it, in the overlay's own framebuffer of the same size."""
        self.overlay.record_timings(self.app.timings, self.renderer.timings)
        size = source.size
        if self._composite is None or self._composite.size != size:
            for obj in (self._composite_fbo, self._composite):
                if obj is not None:
                    obj.release()
            self._composite = self.ctx.texture(size, 4)
            self._composite_fbo = self.ctx.framebuffer(color_attachments=[self._composite])
        assert self._composite_fbo is not None
        self.ctx.copy_framebuffer(self._composite_fbo, source)
        frame = getattr(self.app.render, "last_frame", None)
        entity = self.world.entity(self.selected) if self.selected is not None else None
        if entity is None and self.selected is not None:
            self.selected = None  # the entity went (a reload, a script)
        if entity is not None and frame is not None:
            self.picker.outline(self.world, frame, entity, self._composite_fbo)
        self.events = 0
        self.changed = False
        self.overlay.frame(size, dt, self._composite_fbo)
        return self._composite_fbo

    def read_composite(self) -> np.ndarray:
        """(H, W, 3) uint8: the last composed frame (output, outline, panels); row 0 at the top."""
        assert self._composite is not None
        width, height = self._composite.size
        data = np.frombuffer(self._composite.read(alignment=1), dtype=np.uint8).reshape(height, width, 4)
        return data[::-1, :, :3].copy()

    def close(self) -> None:
        self.log.remove()
        self.overlay.release()
        self.picker.release()
        for obj in (self._composite_fbo, self._composite):
            if obj is not None:
                obj.release()
        self._composite = self._composite_fbo = None
