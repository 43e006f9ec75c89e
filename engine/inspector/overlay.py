"""The inspector's panels, in Dear ImGui (imgui-bundle), and the ImGui context they draw in.

Panels (each a window, shown or hidden from the ``View`` menu of the menu bar):

- **Scene**: the prim tree (entities by prim path; a search field flattens it to the matches),
  a visibility box per prim, click to select; ``Save overrides``, ``Undo`` and the edit count.
- **Entity**: the selected entity's components: Transform (editable), the material's surface inputs,
  the light's inputs, the scripts and their parameters (editable), the rest read-only.
- **Effects**: every settings type of the renderer's catalog on the active camera, one widget per
  field built from the settings schema (engine/settings.py): a checkbox for a bool, a combo for
  choices, a slider between numeric bounds, a drag where a bound is open or names another field,
  the unit in the format and the rule and the doc in the tooltip. A value that breaks the rule is
  refused with it (the status line says why).
- **Timings**: the CPU time of each App stage and the GPU time of each pass (GL timer queries), as
  plots of the last :data:`HISTORY` frames.
- **Log**: shader errors (file:line) first, then the engine's log, warnings and errors coloured.
- **Timeline**: the play head over the stage's time codes: play, pause, step, scrub.

Every edit goes through :class:`~engine.inspector.overrides.Overrides` (USD's session layer).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from typing import TYPE_CHECKING, Any

import glfw
import numpy as np
from imgui_bundle import imgui, implot
from pyglm import glm

from engine import settings as schema
from engine.settings import Effect

if TYPE_CHECKING:
    from engine.inspector.inspector import Inspector

log = logging.getLogger(__name__)

#: Frames of timings the plots show.
HISTORY = 240
#: Items the search shows at most.
SEARCH_LIMIT = 200
PANELS = ("Scene", "Entity", "Effects", "Timings", "Log", "Timeline")
#: Panels open when the overlay first shows.
OPEN = ("Scene", "Entity")

WARNING_COLOR = imgui.ImVec4(1.0, 0.8, 0.3, 1.0)
ERROR_COLOR = imgui.ImVec4(1.0, 0.4, 0.35, 1.0)
DIM_COLOR = imgui.ImVec4(0.65, 0.65, 0.65, 1.0)

#: glfw key -> ImGui key, for the keys ImGui's widgets use (text editing, navigation, shortcuts).
_SPECIAL = {
    "TAB": "tab", "BACKSPACE": "backspace", "ENTER": "enter", "ESCAPE": "escape", "DELETE": "delete",
    "INSERT": "insert", "SPACE": "space", "LEFT": "left_arrow", "RIGHT": "right_arrow", "UP": "up_arrow",
    "DOWN": "down_arrow", "HOME": "home", "END": "end", "PAGE_UP": "page_up", "PAGE_DOWN": "page_down",
    "LEFT_CONTROL": "left_ctrl", "RIGHT_CONTROL": "right_ctrl", "LEFT_SHIFT": "left_shift",
    "RIGHT_SHIFT": "right_shift", "LEFT_ALT": "left_alt", "RIGHT_ALT": "right_alt", "LEFT_SUPER": "left_super",
    "RIGHT_SUPER": "right_super", "MINUS": "minus", "PERIOD": "period", "COMMA": "comma", "SLASH": "slash",
    "KP_ENTER": "keypad_enter", "EQUAL": "equal", "SEMICOLON": "semicolon",
}
_MODIFIERS = {"left_ctrl": "mod_ctrl", "right_ctrl": "mod_ctrl", "left_shift": "mod_shift", "right_shift": "mod_shift",
              "left_alt": "mod_alt", "right_alt": "mod_alt", "left_super": "mod_super", "right_super": "mod_super"}


def _key_map() -> dict[int, Any]:
    out: dict[int, Any] = {}
    for name, key in _SPECIAL.items():
        out[getattr(glfw, f"KEY_{name}")] = getattr(imgui.Key, key)
    for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZ":
        out[getattr(glfw, f"KEY_{c}")] = getattr(imgui.Key, c.lower())
    for d in "0123456789":
        out[getattr(glfw, f"KEY_{d}")] = getattr(imgui.Key, f"_{d}")
    for n in range(1, 13):
        out[getattr(glfw, f"KEY_F{n}")] = getattr(imgui.Key, f"f{n}")
    return out


class Overlay:
    """The ImGui context of one player and its panels. Input arrives through the ``on_*`` methods
    (the player's window forwards its glfw events); :meth:`frame` builds and renders the panels."""

    def __init__(self, inspector: Inspector) -> None:
        from engine.inspector.imgui_gl import ImGuiRenderer

        self.inspector = inspector
        self.context = imgui.create_context()
        imgui.set_current_context(self.context)
        self.plot_context = implot.create_context()
        implot.set_current_context(self.plot_context)
        io = imgui.get_io()
        io.set_ini_filename(None)  # no imgui.ini in the working folder
        self.renderer = ImGuiRenderer(inspector.ctx)
        self._keys = _key_map()
        self._modifier_keys = {k: getattr(imgui.Key, m) for k, m in _MODIFIERS.items()}
        self.open = {name: name in OPEN for name in PANELS}
        #: The status line: the last edit's outcome, or the reason it was refused.
        self.status = ""
        self.status_error = False
        self.search = ""
        #: Screen rectangles (x0, y0, x1, y1, in pixels) of some widgets, by name (for tests and
        #: automation: ``save``, ``undo``, ``search``, ``visible:<prim path>``, ``select:<prim path>``).
        self.rects: dict[str, tuple[float, float, float, float]] = {}
        self.cpu: dict[str, deque[float]] = {}
        self.gpu: dict[str, deque[float]] = {}
        self._euler: dict[str, tuple[float, float, float]] = {}
        #: Open every section (collapsing header) of the panels (for tests: every widget is built).
        self.expand = False
        self._tree: tuple[Any, dict[str, list[str]]] | None = None

    # -- input ----------------------------------------------------------------------------------

    def _current(self) -> Any:
        imgui.set_current_context(self.context)
        implot.set_current_context(self.plot_context)
        return imgui.get_io()

    def on_key(self, key: int, action: int) -> bool:
        """A glfw key event; returns whether ImGui keeps it (a text field is being typed in)."""
        io = self._current()
        typing = bool(io.want_text_input)  # the keys stay the player's unless a text field is typed in
        imgui_key = self._keys.get(key)
        if imgui_key is None:
            return typing
        down = action != glfw.RELEASE
        io.add_key_event(imgui_key, down)
        for name, value in _SPECIAL.items():
            if getattr(glfw, f"KEY_{name}") == key and value in self._modifier_keys:
                io.add_key_event(getattr(imgui.Key, _MODIFIERS[value]), down)
        return typing

    def on_char(self, codepoint: int) -> None:
        io = self._current()
        if 0 < codepoint < 0x10000:
            io.add_input_character(codepoint)

    def on_cursor(self, x: float, y: float) -> None:
        self._current().add_mouse_pos_event(x, y)

    def on_button(self, button: int, down: bool) -> bool:
        """A mouse button (0 left, 1 right, 2 middle); returns whether ImGui keeps it (over a panel)."""
        io = self._current()
        io.add_mouse_button_event(button, down)
        return bool(io.want_capture_mouse)

    def on_scroll(self, dx: float, dy: float) -> bool:
        io = self._current()
        io.add_mouse_wheel_event(dx, dy)
        return bool(io.want_capture_mouse)

    @property
    def wants_mouse(self) -> bool:
        return bool(self._current().want_capture_mouse)

    @property
    def wants_keyboard(self) -> bool:
        return bool(self._current().want_text_input)

    # -- the frame ------------------------------------------------------------------------------

    def record_timings(self, cpu: dict[str, float], gpu: dict[str, float]) -> None:
        """Add one frame's CPU stage seconds and GPU pass milliseconds to the plots' history."""
        for name, seconds in cpu.items():
            self.cpu.setdefault(name, deque(maxlen=HISTORY)).append(1e3 * seconds)
        for name, ms in gpu.items():
            self.gpu.setdefault(name, deque(maxlen=HISTORY)).append(ms)

    def frame(self, size: tuple[int, int], dt: float, target: Any) -> None:
        """Build the panels for a display of `size` pixels and draw them into framebuffer `target`."""
        io = self._current()
        io.display_size = imgui.ImVec2(float(size[0]), float(size[1]))
        io.delta_time = max(dt, 1e-4)
        imgui.new_frame()
        try:
            self._panels(size)
        finally:
            imgui.render()
        self.renderer.render(imgui.get_draw_data(), target)

    def _panels(self, size: tuple[int, int]) -> None:
        self._menu()
        width, height = size
        top = imgui.get_frame_height()
        layout = {
            "Scene": ((0, top), (0.28 * width, 0.6 * (height - top))),
            "Entity": ((0.68 * width, top), (0.32 * width, 0.75 * (height - top))),
            "Effects": ((0.68 * width, top), (0.32 * width, 0.9 * (height - top))),
            "Timings": ((0.28 * width, 0.65 * height), (0.4 * width, 0.35 * height)),
            "Log": ((0, 0.6 * height + top), (0.28 * width, 0.4 * height - top)),
            "Timeline": ((0.28 * width, top), (0.4 * width, 0.2 * height)),
        }
        draw = {"Scene": self._scene, "Entity": self._entity, "Effects": self._effects, "Timings": self._timings,
                "Log": self._log, "Timeline": self._timeline}
        for name in PANELS:
            if not self.open[name]:
                continue
            pos, extent = layout[name]
            imgui.set_next_window_pos(imgui.ImVec2(*pos), imgui.Cond_.first_use_ever.value)
            imgui.set_next_window_size(imgui.ImVec2(*extent), imgui.Cond_.first_use_ever.value)
            expanded, still_open = imgui.begin(name, True)
            if expanded:
                draw[name]()
            imgui.end()
            if still_open is False:
                self.open[name] = False
        self.inspector.reveal = False

    def _say(self, text: str, error: bool = False) -> None:
        self.status, self.status_error = text, error
        (log.warning if error else log.info)("inspector: %s", text)

    def _menu(self) -> None:
        inspector = self.inspector
        if not imgui.begin_main_menu_bar():
            return
        if imgui.begin_menu("View"):
            for name in PANELS:
                _, self.open[name] = imgui.menu_item(name, "", self.open[name])
            imgui.separator()
            if imgui.menu_item_simple("Hide overlay", "Tab"):
                inspector.visible = False
            imgui.end_menu()
        if imgui.begin_menu("Edit"):
            if imgui.menu_item_simple("Undo", "Ctrl+Z", enabled=bool(inspector.overrides.history)):
                inspector.undo()
            if imgui.menu_item_simple("Save overrides", "Ctrl+S"):
                inspector.save()
            imgui.end_menu()
        unsaved = inspector.overrides.unsaved
        if unsaved:
            imgui.text_colored(WARNING_COLOR, f"{unsaved} unsaved")
        if self.status:
            imgui.text_colored(ERROR_COLOR if self.status_error else DIM_COLOR, self.status)
        imgui.end_main_menu_bar()

    def _rect(self, name: str) -> None:
        a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        self.rects[name] = (a.x, a.y, b.x, b.y)

    # -- Scene ----------------------------------------------------------------------------------

    def _children(self) -> dict[str, list[str]]:
        world = self.inspector.world
        stamp = (len(world), world.scene_revision)
        if self._tree is None or self._tree[0] != stamp:
            children: dict[str, list[str]] = {}
            for path in sorted(world.paths()):
                if path.startswith("/__speculum"):
                    continue
                parent = path.rsplit("/", 1)[0] or "/"
                children.setdefault(parent, []).append(path)
            self._tree = (stamp, children)
        return self._tree[1]

    def _scene(self) -> None:
        inspector = self.inspector
        if imgui.button("Save overrides"):
            inspector.save()
        self._rect("save")
        imgui.same_line()
        if imgui.button("Undo"):
            inspector.undo()
        self._rect("undo")
        imgui.set_item_tooltip(f"{len(inspector.overrides.history)} edit(s) to undo")
        _, self.search = imgui.input_text("search", self.search)
        self._rect("search")
        imgui.separator()
        imgui.begin_child("tree")  # the buttons stay in view while the tree scrolls
        try:
            self._tree_rows()
        finally:
            imgui.end_child()

    def _tree_rows(self) -> None:
        children = self._children()
        if self.search.strip():
            needle = self.search.strip().lower()
            found = [p for group in children.values() for p in group if needle in p.lower()]
            for path in sorted(found)[:SEARCH_LIMIT]:
                self._prim_row(path, leaf=True, label=path)
            if len(found) > SEARCH_LIMIT:
                imgui.text_colored(DIM_COLOR, f"... {len(found) - SEARCH_LIMIT} more")
            return
        for path in children.get("/", []):
            self._prim_node(path, children)

    def _prim_node(self, path: str, children: dict[str, list[str]]) -> None:
        kids = children.get(path, [])
        selected = self.inspector.selected
        reveal = self.inspector.reveal and selected is not None and selected.startswith(path + "/")
        opened = self._prim_row(path, leaf=not kids, label=path.rsplit("/", 1)[-1], reveal=reveal)
        if opened:
            for child in kids:
                self._prim_node(child, children)
            imgui.tree_pop()

    def _prim_row(self, path: str, leaf: bool, label: str, reveal: bool = False) -> bool:
        inspector = self.inspector
        imgui.push_id(path)
        visible = inspector.is_visible(path)
        changed, visible = imgui.checkbox("##visible", visible)
        self._rect(f"visible:{path}")
        if changed:
            inspector.set_visible(path, visible)
        imgui.same_line()
        flags = imgui.TreeNodeFlags_.open_on_arrow.value | imgui.TreeNodeFlags_.span_avail_width.value
        if leaf:
            flags |= imgui.TreeNodeFlags_.leaf.value | imgui.TreeNodeFlags_.no_tree_push_on_open.value
        if inspector.selected == path:
            flags |= imgui.TreeNodeFlags_.selected.value
        if reveal:  # the selection was picked in the view: open the way to it
            imgui.set_next_item_open(True, imgui.Cond_.always.value)
        opened = imgui.tree_node_ex(label, flags)
        self._rect(f"select:{path}")
        if imgui.is_item_clicked() and not imgui.is_item_toggled_open():
            inspector.select(path)
        if inspector.selected == path and inspector.reveal:
            imgui.set_scroll_here_y()
        imgui.pop_id()
        return bool(opened and not leaf)

    # -- Entity ---------------------------------------------------------------------------------

    def _entity(self) -> None:
        from engine.components.transform import Transform

        inspector = self.inspector
        path = inspector.selected
        world = inspector.world
        entity = world.entity(path) if path is not None else None
        if path is None or entity is None:
            imgui.text_colored(DIM_COLOR, "click an object in the view, or a prim in Scene")
            return
        imgui.text(path)
        prim = inspector.overrides.stage.GetPrimAtPath(path)
        imgui.text_colored(DIM_COLOR, str(prim.GetTypeName()) if prim else "(not in the stage)")
        transform = world.try_component(entity, Transform)
        if transform is not None and imgui.collapsing_header("Transform", imgui.TreeNodeFlags_.default_open.value):
            self._transform(path, transform)
        handled: set[type] = {Transform}
        handled |= self._material(entity)
        handled |= self._light(path, entity)
        handled |= self._scripts(path, entity)
        for component in world.components_of(entity):
            if type(component) in handled or type(component) in inspector.catalog_types:
                continue
            if self.expand:
                imgui.set_next_item_open(True)
            if imgui.collapsing_header(type(component).__name__):
                _fields(component)

    def _transform(self, path: str, transform: Any) -> None:
        t = transform.translation
        q = transform.rotation
        s = transform.scale
        changed_t, tv = imgui.drag_float3("translate", [t.x, t.y, t.z], 0.01)
        active = imgui.is_item_active()
        first = imgui.is_item_activated()
        euler = self._euler.get(path)
        if euler is None or not imgui.is_any_item_active():
            e: Any = glm.eulerAngles(q)  # radians about x, y, z
            euler = (math.degrees(e.x), math.degrees(e.y), math.degrees(e.z))
        changed_r, rv = imgui.drag_float3("rotate (deg)", list(euler), 0.5)
        first |= imgui.is_item_activated()
        active |= imgui.is_item_active()
        changed_s, sv = imgui.drag_float3("scale", [s.x, s.y, s.z], 0.01)
        first |= imgui.is_item_activated()
        active |= imgui.is_item_active()
        self._euler[path] = tuple(rv) if changed_r else euler  # type: ignore[assignment]
        if changed_t or changed_r or changed_s:
            rotation = glm.quat(glm.radians(glm.vec3(*rv))) if changed_r else q
            self.inspector.edit(lambda: self.inspector.overrides.set_transform(
                path, tuple(tv), (rotation.w, rotation.x, rotation.y, rotation.z), tuple(sv), coalesce=not first),
                f"{path} transform")
        del active

    def _material(self, entity: int) -> set[type]:
        from pxr import UsdShade

        from engine.components.render import MeshRenderer

        inspector = self.inspector
        renderer = inspector.world.try_component(entity, MeshRenderer)
        if renderer is None:
            return set()
        if imgui.collapsing_header("MeshRenderer"):
            _fields(renderer)
        keys = [renderer.material, *(renderer.materials or [])]
        for key in dict.fromkeys(k for k in keys if k):
            prim = inspector.overrides.stage.GetPrimAtPath(key)
            if not prim or not prim.IsA(UsdShade.Material):
                continue
            if not imgui.collapsing_header(f"Material {key.rsplit('/', 1)[-1]}",
                                           imgui.TreeNodeFlags_.default_open.value):
                continue
            shader, _, _ = UsdShade.Material(prim).ComputeSurfaceSource()
            if not shader:
                imgui.text_colored(DIM_COLOR, "no surface shader")
                continue
            imgui.text_colored(DIM_COLOR, str(shader.GetPath()))
            self._inputs(shader.GetPrim())
        return {MeshRenderer}

    def _light(self, path: str, entity: int) -> set[type]:
        from pxr import UsdLux

        from engine.components.render import DirectionalLight, Environment, LocalLight

        prim = self.inspector.overrides.stage.GetPrimAtPath(path)
        if not prim or not prim.HasAPI(UsdLux.LightAPI):
            return set()
        if imgui.collapsing_header("Light", imgui.TreeNodeFlags_.default_open.value):
            self._inputs(prim)
        return {DirectionalLight, LocalLight, Environment}

    def _inputs(self, prim: Any) -> None:
        """Widgets for the ``inputs:`` attributes of `prim` (a light, a shader) by their USD type."""
        from pxr import UsdShade

        path = str(prim.GetPath())
        for attribute in prim.GetAttributes():
            name = attribute.GetName()
            if not name.startswith("inputs:"):
                continue
            if UsdShade.Input(attribute).HasConnectedSource():
                imgui.text_colored(DIM_COLOR, f"{name[7:]}: connected")
                continue
            self._usd_widget(path, attribute)

    def _usd_widget(self, path: str, attribute: Any) -> None:
        name = attribute.GetName()
        label = name.split(":", 1)[-1]
        type_name = str(attribute.GetTypeName())
        value = attribute.Get()
        changed, new = False, value
        if type_name in ("float", "double"):
            changed, new = imgui.drag_float(label, float(value if value is not None else 0.0), 0.01)
        elif type_name == "int":
            changed, new = imgui.drag_int(label, int(value if value is not None else 0))
        elif type_name == "bool":
            changed, new = imgui.checkbox(label, bool(value))
        elif type_name in ("color3f", "color3d"):
            v = list(value) if value is not None else [0.0, 0.0, 0.0]
            changed, new = imgui.color_edit3(label, v, imgui.ColorEditFlags_.float.value)
            new = tuple(new)
        elif type_name in ("float3", "double3", "vector3f", "normal3f", "point3f"):
            v = list(value) if value is not None else [0.0, 0.0, 0.0]
            changed, new = imgui.drag_float3(label, v, 0.01)
            new = tuple(new)
        elif type_name == "token":
            allowed = [str(t) for t in (attribute.GetMetadata("allowedTokens") or [])]
            if allowed:
                current = allowed.index(str(value)) if str(value) in allowed else 0
                changed, index = imgui.combo(label, current, allowed)
                new = allowed[index]
            else:
                imgui.text(f"{label}: {value}")
        else:
            imgui.text(f"{label}: {_short(value)}")
        first = imgui.is_item_activated()
        if changed:
            self.inspector.edit(lambda: self.inspector.overrides.set_input(path, name, new, coalesce=not first),
                                f"{path}.{name}")

    def _scripts(self, path: str, entity: int) -> set[type]:
        from engine.components.scene import ScriptSpec
        from engine.scripts import Scripts
        from engine.scripts.base import parameters

        inspector = self.inspector
        holder = inspector.world.try_component(entity, Scripts)
        spec = inspector.world.try_component(entity, ScriptSpec)
        if holder is None or not holder.instances:
            return {Scripts, ScriptSpec} if spec is not None else set()
        if not imgui.collapsing_header("Scripts", imgui.TreeNodeFlags_.default_open.value):
            return {Scripts, ScriptSpec}
        for index, script in enumerate(holder.instances):
            script_id = type(script).script_id or type(script).__name__
            in_usd = spec is not None and script_id in spec.ids
            imgui.push_id(f"script{index}")
            imgui.text(script_id + ("" if in_usd else "  (not in the scene: edits are not kept)"))
            for name, param in parameters(type(script)).items():
                value = getattr(script, name, param.default)
                changed, new = _param_widget(name, param.kind, value)
                first = imgui.is_item_activated()
                if not changed:
                    continue
                if in_usd:
                    self._script_param(path, script_id, name, param.kind, new, coalesce=not first)
                else:
                    setattr(script, name, _as_param(param.kind, new))
            imgui.pop_id()
        return {Scripts, ScriptSpec}

    def _script_param(self, path: str, script_id: str, name: str, kind: str, value: Any, coalesce: bool) -> None:
        overrides = self.inspector.overrides
        self.inspector.edit(lambda: overrides.set_script_param(path, script_id, name, kind, value, coalesce=coalesce),
                            f"{script_id}.{name}")

    # -- Effects --------------------------------------------------------------------------------

    def _effects(self) -> None:
        inspector = self.inspector
        world = inspector.world
        camera = world.active_camera
        if camera is None:
            imgui.text_colored(DIM_COLOR, "no camera")
            return
        camera_path = world.path_of(camera)
        imgui.text_colored(DIM_COLOR, f"camera {camera_path}")
        catalog = inspector.catalog
        for cls in catalog:
            settings = world.try_component(camera, cls)
            key: str = getattr(cls, "key", cls.__name__)
            title = key
            if settings is None:
                imgui.text_colored(DIM_COLOR, f"{title}: off (not on the camera)")
                continue
            if isinstance(settings, Effect) and not settings.enabled:
                title += " (off)"
            if self.expand:
                imgui.set_next_item_open(True)
            if not imgui.collapsing_header(f"{title}###{key}"):
                continue
            imgui.push_id(key)
            for f in schema.fields(cls):
                self._setting(camera_path, settings, f)
            imgui.pop_id()

    def _setting(self, camera_path: str, settings: Any, f: schema.Field) -> None:
        catalog = self.inspector.catalog
        value = getattr(settings, f.name)
        spec = f.spec
        unit = f" {spec.unit}" if spec.unit and spec.unit not in ("count", "bool") else ""
        choices = schema._choices(f, catalog)
        changed, new = False, value
        if f.kind == "bool":
            changed, new = imgui.checkbox(f.name, bool(value))
        elif choices is not None:
            items = [str(c) for c in choices]
            current = items.index(str(value)) if str(value) in items else 0
            changed, index = imgui.combo(f.name, current, items)
            new = choices[index]
        elif f.kind in ("int", "float"):
            low = _number(spec.ge if spec.ge is not None else spec.gt)
            high = _number(spec.le if spec.le is not None else spec.lt)
            if f.kind == "int":
                if low is not None and high is not None and high - low <= 4096 and not spec.power_of_two:
                    changed, new = imgui.slider_int(f.name, int(value), int(low), int(high), f"%d{unit}")
                else:
                    changed, new = imgui.drag_int(f.name, int(value), 1.0, int(low or 0), int(high or 0),
                                                  f"%d{unit}")
            else:
                if low is not None and high is not None and high - low <= 1000:
                    changed, new = imgui.slider_float(f.name, float(value), low, high, f"%.3f{unit}")
                else:
                    speed = max(abs(float(value)) * 0.01, 0.001)
                    changed, new = imgui.drag_float(f.name, float(value), speed, low or 0.0, high or 0.0,
                                                    f"%.4g{unit}")
        elif f.kind == "float3":
            if "color" in f.name or "tint" in f.name:
                changed, new = imgui.color_edit3(f.name, list(value), imgui.ColorEditFlags_.float.value)
            else:
                changed, new = imgui.drag_float3(f.name, list(value), 0.01)
            new = tuple(float(c) for c in new)
        else:
            changed, new = imgui.input_text(f.name, str(value), imgui.InputTextFlags_.enter_returns_true.value)
        first = imgui.is_item_activated()
        rule = schema.rule_text(f, catalog)
        imgui.set_item_tooltip(f"{f.label}{unit}: {spec.doc}" + (f"\nvalid: {rule}" if rule else ""))
        if changed and new != value:
            self.inspector.set_setting(camera_path, settings, f.name, new, coalesce=not first)

    # -- Timings, Log, Timeline ---------------------------------------------------------------

    def _timings(self) -> None:
        for title, series in (("CPU stages (ms)", self.cpu), ("GPU passes (ms, timer queries)", self.gpu)):
            if not series:
                imgui.text_colored(DIM_COLOR, f"{title}: none yet")
                continue
            latest = ", ".join(f"{name} {values[-1]:.2f}" for name, values in series.items() if values)
            imgui.text_wrapped(f"{title}: {latest}")
            if implot.begin_plot(f"##{title}", imgui.ImVec2(-1, 140)):
                implot.setup_axes("frame", "ms", implot.AxisFlags_.auto_fit.value, implot.AxisFlags_.auto_fit.value)
                for name, values in series.items():
                    implot.plot_line(name, np.asarray(values, dtype=np.float32))
                implot.end_plot()

    def _log(self) -> None:
        inspector = self.inspector
        for error in inspector.renderer.shaders.errors():
            imgui.text_colored(ERROR_COLOR, error)
        buffer = inspector.log
        imgui.text_colored(DIM_COLOR, f"{buffer.warnings} warning(s), {buffer.errors} error(s)")
        imgui.begin_child("lines")
        for line in tuple(buffer.lines):  # (the file watcher's thread may log meanwhile)
            text = f"{line.name.removeprefix('engine.')}: {line.message}"
            if line.level >= logging.ERROR:
                imgui.text_colored(ERROR_COLOR, text)
            elif line.level >= logging.WARNING:
                imgui.text_colored(WARNING_COLOR, text)
            else:
                imgui.text_unformatted(text)
        if imgui.get_scroll_y() >= imgui.get_scroll_max_y():
            imgui.set_scroll_here_y(1.0)
        imgui.end_child()

    def _timeline(self) -> None:
        timeline = self.inspector.world.timeline
        if not timeline.animated:
            imgui.text_colored(DIM_COLOR, f"nothing animates (time codes {timeline.start:g}..{timeline.end:g})")
        if imgui.button("Pause" if timeline.playing else "Play"):
            timeline.playing = not timeline.playing
            self.inspector.changed = True
        imgui.same_line()
        if imgui.button("<"):
            timeline.playing = False
            timeline.step(-1)
            self.inspector.changed = True
        imgui.same_line()
        if imgui.button(">"):
            timeline.playing = False
            timeline.step(1)
            self.inspector.changed = True
        imgui.same_line()
        imgui.text(f"{timeline.rate:g} codes/s")
        high = max(timeline.end, timeline.start + 1e-3)
        changed, time = imgui.slider_float("time code", float(timeline.time), timeline.start, high, "%.2f")
        if changed:
            timeline.playing = False
            timeline.seek(time)
            self.inspector.changed = True

    def release(self) -> None:
        self._current()
        self.renderer.release()
        implot.destroy_context(self.plot_context)
        imgui.destroy_context(self.context)


# -- helpers ----------------------------------------------------------------------------------------


def _number(bound: Any) -> float | None:
    """A bound that is a plain number (a bound naming another field, or derived, gives None)."""
    if isinstance(bound, int | float) and not isinstance(bound, bool) and math.isfinite(float(bound)):
        return float(bound)
    return None


def _short(value: Any) -> str:
    text = f"{value:.4g}" if isinstance(value, float) else repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _fields(component: Any) -> None:
    """A component's fields, read-only."""
    import dataclasses

    if not dataclasses.is_dataclass(component):
        imgui.text_colored(DIM_COLOR, _short(component))
        return
    for f in dataclasses.fields(component):
        imgui.text_colored(DIM_COLOR, f"{f.name}: {_short(getattr(component, f.name, None))}")


def _param_widget(name: str, kind: str, value: Any) -> tuple[bool, Any]:
    """A widget for a script parameter of `kind` (engine/scripts/params.py); (changed, value)."""
    if kind == "float":
        return imgui.drag_float(name, float(value), 0.01)
    if kind == "int":
        return imgui.drag_int(name, int(value))
    if kind == "bool":
        return imgui.checkbox(name, bool(value))
    if kind in ("vec3", "dvec3"):
        changed, v = imgui.drag_float3(name, [value.x, value.y, value.z], 0.01)
        return changed, tuple(v)
    if kind == "string":
        return imgui.input_text(name, str(value), imgui.InputTextFlags_.enter_returns_true.value)
    imgui.text_colored(DIM_COLOR, f"{name}: {_short(value)}")
    return False, value


def _as_param(kind: str, value: Any) -> Any:
    if kind in ("vec3", "dvec3"):
        return (glm.vec3 if kind == "vec3" else glm.dvec3)(*value)
    return value


__all__ = ["Overlay"]
