"""`speculum play`: a glfw window on a scene, a fly camera, live toggles, and hot reload.

The window owns the GL context (main thread only, as GL and glfw require). Each frame: glfw events
fill the App's :class:`~engine.input.Input`, the player's own keys act, ``App.step`` runs the frame
(hot-reload changes first, then the systems), and the renderer's output is blitted to the window.

Frames are drawn on demand (as Blender's viewport, usdview or Bevy's ``desktop_app`` mode do): once
nothing has changed for :data:`SETTLE_FRAMES` frames (more while a pass accumulates over frames:
``Renderer.frames_wanted``: TAA's 16-frame jitter cycle, stochastic SSR's running mean, SSR reuse) -- no
input, no file handed out by hot reload, no resize -- and no running script animates
(``Script.animating``; FlyCamera does not), the player waits in glfw for input, and the file watcher
wakes it (``glfw.post_empty_event``) when a watched file changes, so a save is drawn at once instead
of after the frame in flight. ``--continuous`` (or ``--frames N``, for automation) draws every frame.

Keys (besides the camera's): F1 SSAO, F2 SSR, F3 shadows (each toggles its settings component on
the camera, where the renderer has that pass), V / shift+V cycle the debug views, F12 screenshot
(a PNG next to the scene), Tab shows and hides the inspector (engine/inspector/, docs/inspector.md:
panels drawn after tone mapping, click to select, edits kept as USD overrides), Esc quits. An
animated scene plays its time-code range and loops: space pauses and resumes, left and right step a
time code back and forth (and pause); while it plays the frames are drawn continuously. The window
title shows the time code (when the scene animates), the frame time and each system's share; on
exit a summary of frame times is logged.
"""

from __future__ import annotations

import logging
import statistics
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import glfw
import moderngl

from engine import imageio
from engine.app import App
from engine.components.render import Camera
from engine.input import Input
from engine.render.renderer import Renderer
from engine.render.shaders import ShaderLibrary
from engine.settings import Effect
from engine.systems.render import RenderSystem

log = logging.getLogger(__name__)

NO_DISPLAY = (
    "speculum play needs a display and none could be opened ({reason}). On a machine without a "
    "screen, run it under a virtual one: `xvfb-run -a speculum play ...`, or render headless with "
    "`speculum render SCENE -o out.png`."
)

#: glfw key code -> engine key name (glfw's KEY_* name without KEY_, lowercased; engine/input.py).
KEY_NAMES: dict[int, str] = {
    getattr(glfw, name): name[4:].lower() for name in dir(glfw) if name.startswith("KEY_") and name != "KEY_UNKNOWN"
}
BUTTON_NAMES = {glfw.MOUSE_BUTTON_LEFT: "left", glfw.MOUSE_BUTTON_RIGHT: "right", glfw.MOUSE_BUTTON_MIDDLE: "middle"}

#: Player key -> the key of the effect it switches on and off (its settings' ``enabled``).
TOGGLES = {"f1": "ssao", "f2": "ssr", "f3": "shadows"}
#: Frames still drawn, on demand, after the last change: what reads the previous frame (SSR's
#: history) catches up -- the change, its reflection, the reflection's reflection.
SETTLE_FRAMES = 3
#: Longest idle wait, seconds, before the player looks again (input or a file change wakes it sooner).
IDLE_TIMEOUT = 0.5


class NoDisplayError(RuntimeError):
    """glfw could not open a window (no X server / Wayland compositor reachable)."""


@dataclass(slots=True)
class PlayOptions:
    """What `speculum play` was asked for. size: window (width, height) in screen pixels."""

    scene: Path | None = None
    size: tuple[int, int] = (1280, 720)
    fullscreen: bool = False
    vsync: bool = True
    frames: int | None = None
    screenshot: Path | None = None
    camera: str | None = None
    overrides: list[str] = field(default_factory=list)
    view: str | None = None
    trust: bool = False
    watch: bool = True
    shaders: Path | None = None
    """Shader folder to compile (and hot-reload) instead of the shipped one."""
    continuous: bool = False
    """Draw every frame, even when nothing changed (default: on demand, see the module docstring)."""
    time: float | None = None
    """The time code to start at (default: the stage's startTimeCode)."""
    subdivision: int | None = None
    """Every subdivision surface's level (default: per mesh)."""
    inspector: bool = False
    """Show the inspector's overlay from the start (Tab shows and hides it)."""
    overlay_in_screenshot: bool = False
    """Screenshots show the overlay when it is shown (default: the rendered frame alone)."""


class Window:
    """A glfw window with an OpenGL 4.3 core context whose events fill an Input."""

    def __init__(self, size: tuple[int, int], title: str, input_state: Input, *, fullscreen: bool = False,
                 vsync: bool = True) -> None:
        errors: list[str] = []
        glfw.set_error_callback(lambda code, text: errors.append(text.decode() if isinstance(text, bytes) else text))
        if not glfw.init():
            raise NoDisplayError(NO_DISPLAY.format(reason="; ".join(errors) or "glfw.init failed"))
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 4)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.RESIZABLE, True)
        monitor = glfw.get_primary_monitor() if fullscreen else None
        if monitor is not None:
            mode = glfw.get_video_mode(monitor)
            size = (mode.size.width, mode.size.height)
        handle = glfw.create_window(size[0], size[1], title, monitor, None)
        if not handle:
            glfw.terminate()
            raise NoDisplayError(NO_DISPLAY.format(reason="; ".join(errors) or "no window"))
        self.handle = handle
        self.input = input_state
        #: Gets the events first (the inspector, engine/inspector/inspector.py): what it keeps
        #: does not reach `input`. Cursor positions are given to it in framebuffer pixels.
        self.listener: Any = None
        glfw.make_context_current(handle)
        glfw.swap_interval(1 if vsync else 0)
        x, y = glfw.get_cursor_pos(handle)
        input_state.mouse_position.x, input_state.mouse_position.y = x, y
        glfw.set_key_callback(handle, self._on_key)
        glfw.set_mouse_button_callback(handle, self._on_button)
        glfw.set_cursor_pos_callback(handle, self._on_cursor)
        glfw.set_scroll_callback(handle, self._on_scroll)
        glfw.set_char_callback(handle, self._on_char)
        #: The window system asked for its content again (uncovered, say): draw, even on demand.
        self.damaged = False
        glfw.set_window_refresh_callback(handle, lambda _w: setattr(self, "damaged", True))

    def _on_key(self, _window: Any, key: int, _scancode: int, action: int, mods: int) -> None:
        kept = self.listener is not None and self.listener.on_key(key, action, mods)
        name = KEY_NAMES.get(key)
        if name is None:
            return
        if action == glfw.PRESS and not kept:
            self.input.press(name)
        elif action == glfw.RELEASE:
            self.input.release(name)

    def _on_button(self, _window: Any, button: int, action: int, _mods: int) -> None:
        kept = self.listener is not None and self.listener.on_button(button, action)
        name = BUTTON_NAMES.get(button)
        if name is None:
            return
        if action == glfw.PRESS and not kept:
            self.input.press_button(name)
        elif action == glfw.RELEASE:
            self.input.release_button(name)

    def _on_cursor(self, _window: Any, x: float, y: float) -> None:
        self.input.move_mouse(x, y)
        if self.listener is not None:
            wx, wy = glfw.get_window_size(self.handle)
            fx, fy = self.framebuffer_size
            self.listener.on_cursor(x * fx / max(wx, 1), y * fy / max(wy, 1))

    def _on_scroll(self, _window: Any, dx: float, dy: float) -> None:
        if self.listener is None or not self.listener.on_scroll(dx, dy):
            self.input.scroll_by(dx, dy)

    def _on_char(self, _window: Any, codepoint: int) -> None:
        if self.listener is not None:
            self.listener.on_char(codepoint)

    @property
    def framebuffer_size(self) -> tuple[int, int]:
        w, h = glfw.get_framebuffer_size(self.handle)
        return max(1, w), max(1, h)

    def should_close(self) -> bool:
        return bool(glfw.window_should_close(self.handle))

    def close(self) -> None:
        glfw.set_window_should_close(self.handle, True)

    def set_title(self, title: str) -> None:
        glfw.set_window_title(self.handle, title)

    def context(self) -> moderngl.Context:
        """The window's GL context, current on this thread."""
        return moderngl.create_context(require=430)

    def screen(self, ctx: moderngl.Context) -> moderngl.Framebuffer:
        """Where a frame is presented: the window's default framebuffer."""
        return ctx.screen

    def poll(self) -> None:
        glfw.poll_events()

    def wait(self, timeout: float) -> None:
        """Sleep until an event comes (input, a resize, :meth:`wake`) or `timeout` seconds pass."""
        glfw.wait_events_timeout(timeout)

    @staticmethod
    def wake() -> None:
        """End a :meth:`wait` from any thread (``glfw.post_empty_event`` may be called from any)."""
        glfw.post_empty_event()

    def swap(self) -> None:
        glfw.swap_buffers(self.handle)

    def destroy(self) -> None:
        glfw.destroy_window(self.handle)
        glfw.terminate()


class HeadlessWindow:
    """A stand-in for :class:`Window` without a display: a headless EGL context (on a GPU machine,
    the GPU's driver) and an offscreen framebuffer that frames are presented to; no input ever
    comes, :meth:`wake` ends a :meth:`wait`, and :meth:`swap` waits for the GPU. For measuring the
    player's loop where no window can open (tools/bench_reload.py --headless)."""

    def __init__(self, size: tuple[int, int], input_state: Input) -> None:
        from engine.render.gpu import create_context

        self.input = input_state
        self.damaged = False
        self.framebuffer_size = size
        #: As Window.listener (no events come; tests call the inspector directly).
        self.listener: Any = None
        #: What the player last set as the window title.
        self.title = ""
        self._ctx = create_context()
        self._screen = self._ctx.simple_framebuffer(size, components=4)
        self._woken = threading.Event()
        self._closed = False

    def context(self) -> moderngl.Context:
        return self._ctx

    def screen(self, ctx: moderngl.Context) -> moderngl.Framebuffer:
        return self._screen

    def poll(self) -> None:
        pass

    def wait(self, timeout: float) -> None:
        self._woken.wait(timeout)
        self._woken.clear()

    def wake(self) -> None:
        self._woken.set()

    def swap(self) -> None:
        self._ctx.finish()

    def set_title(self, title: str) -> None:
        self.title = title

    def should_close(self) -> bool:
        return self._closed

    def close(self) -> None:
        self._closed = True

    def destroy(self) -> None:
        self._screen.release()
        self._ctx.release()


class Player:
    """One window on one scene: the App, its renderer, the player's keys and hot reload. `window`:
    a :class:`HeadlessWindow` to run without a display (default: a glfw :class:`Window`)."""

    def __init__(self, options: PlayOptions, window: Window | HeadlessWindow | None = None) -> None:
        from engine.hotreload import HotReload
        from engine.session import apply_camera_overrides, open_scene, start_animation

        self.options = options
        self.window = window if window is not None else Window(
            options.size, "Speculum", Input(), fullscreen=options.fullscreen, vsync=options.vsync)
        try:
            self.ctx = self.window.context()
            world, self.loaded = open_scene(options.scene, options.camera, trust=options.trust,
                                            subdivision_level=options.subdivision)
            apply_camera_overrides(world, options.overrides, options.view)
            animator = start_animation(world, self.loaded, options.time, loop=True)
        except Exception:
            self.window.destroy()
            raise
        self.scene_path = Path(self.loaded.root_layer)
        library = ShaderLibrary(self.ctx, root=options.shaders) if options.shaders is not None else None
        self.renderer = Renderer(self.ctx, size=self.window.framebuffer_size, shaders=library)
        self.renderer.profile = True  # GPU time per pass (GL timer queries) for the title and summary
        self.reload = HotReload()
        self.app = App(world, render=RenderSystem(self.renderer), reload=self.reload if options.watch else None,
                       animator=animator)
        self.window.input = self.app.input  # the window's events now feed what the scripts read
        self._attach_fly_camera()
        self._present_fbo = self.ctx.framebuffer(color_attachments=[self.renderer.output])
        self.frame_times: list[float] = []
        self.stage_times: dict[str, list[float]] = {}
        self.pass_times: dict[str, list[float]] = {}
        self._previous: float | None = None
        #: Draw only when something may have changed (see the module docstring).
        self.on_demand = not options.continuous and options.frames is None
        #: Frames still to draw before waiting (on demand).
        self._settle = self._settle_frames()
        self._waiting = False
        self._titled_at: float | None = None
        #: How many times the loop waited instead of drawing (on demand).
        self.waits = 0
        #: The scene's hot reload (None until watched, or until the inspector needs it).
        self.scene_reloader: Any = None
        #: The inspector (engine/inspector/), made when the overlay first shows.
        self.inspector: Any = None
        if options.watch:
            self._watch()
        if options.inspector:
            self.toggle_inspector()

    # -- setup --------------------------------------------------------------------------------

    def _attach_fly_camera(self) -> None:
        """Give the camera the built-in FlyCamera when it has no script of its own."""
        from engine.scripts import Scripts, attach
        from engine.scripts.builtins import FlyCamera

        world = self.app.world
        camera = world.active_camera
        if camera is None or not world.has_component(camera, Camera):
            log.warning("the scene has no camera: nothing to fly")
            return
        holder = world.try_component(camera, Scripts)
        if holder is None or not holder.instances:
            attach(world, camera, FlyCamera())

    def _watch(self) -> None:
        from engine.hotreload import watch_scene, watch_scripts, watch_shaders, watch_textures
        from engine.scene.reconcile import SceneReloader
        from engine.scripts import attach_scene_scripts

        def attach_new(world: Any, entities: list[int]) -> None:
            attach_scene_scripts(world, self.scene_path, trust=self.options.trust, entities=entities)

        watch_shaders(self.reload, self.renderer.shaders)
        self.scene_reloader = SceneReloader(self.app.world, self.loaded, on_scripts=attach_new)
        watch_scene(self.reload, self.scene_reloader)
        watch_textures(self.reload, self.app.world)
        watch_scripts(self.reload, self.app.world, self.scene_path.parent / "scripts")
        self.reload.watcher.on_event = self.window.wake  # ends an idle wait (from the observer's thread)
        self.reload.start()

    def toggle_inspector(self) -> bool:
        """Show or hide the inspector's overlay (made the first time); returns whether it shows."""
        if self.inspector is None:
            from engine.inspector.inspector import Inspector
            from engine.scene.reconcile import SceneReloader
            from engine.scripts import attach_scene_scripts

            if self.scene_reloader is None:
                self.scene_reloader = SceneReloader(
                    self.app.world, self.loaded,
                    on_scripts=lambda world, entities: attach_scene_scripts(
                        world, self.scene_path, trust=self.options.trust, entities=entities))
            self.inspector = Inspector(self.app, self.renderer, self.loaded, self.scene_reloader)
            self.window.listener = self.inspector
        return bool(self.inspector.toggle())

    # -- the loop -----------------------------------------------------------------------------

    def run(self) -> int:
        """Run until the window closes, Esc, or `frames` frames; returns the exit status."""
        try:
            while not self.window.should_close():
                self.turn()
                if self.options.frames is not None and len(self.frame_times) >= self.options.frames:
                    break
            if self.options.screenshot is not None:
                self.screenshot(self.options.screenshot)
        finally:
            self._summary()
            self.close()
        return 0

    def turn(self) -> bool:
        """One turn of the loop (what :meth:`run` repeats): a frame, or -- drawing on demand, with
        nothing changed -- a wait for input or a file change, then a frame if one came. Returns
        whether a frame was drawn."""
        if self.on_demand and self._settle <= 0 and not self.app.scripts.animating() and not self._playing() \
                and not self.app.arrays.animating():
            due = self.reload.watcher.due() if self.options.watch else None
            timeout = IDLE_TIMEOUT if due is None else min(IDLE_TIMEOUT, due)
            if timeout > 0:
                if not self._waiting:  # the title shows the state waited in (a shader error, say)
                    self._waiting = True
                    self.window.set_title(self._title() + " - waiting for a change")
                self.waits += 1
                self.window.wait(timeout)
            due = self.reload.watcher.due() if self.options.watch else None
            resized = self.window.framebuffer_size != self.renderer.size
            overlay = self.inspector is not None and self.inspector.wants_frame()
            if not (self.app.input.active() or resized or self.window.damaged or overlay
                    or (due is not None and due <= 0)):
                return False
            self._previous = None  # nothing moved while waiting: the next frame starts time afresh
        self._waiting = False
        self.frame()
        return True

    def _playing(self) -> bool:
        """Whether the scene's animation is playing (frames must follow one another)."""
        timeline = self.app.world.timeline
        return timeline.animated and timeline.playing

    def _settle_frames(self) -> int:
        """Frames to draw after a change before waiting: SETTLE_FRAMES, or as many as a pass of the
        last frame wants for what it accumulates (Renderer.frames_wanted: TAA's jitter cycle, the
        stochastic SSR's running mean of 1 / alpha frames, SSR reuse's four phases)."""
        return max(SETTLE_FRAMES, self.renderer.frames_wanted())

    def frame(self) -> None:
        """One frame: window events, the player's keys, the App's frame (hot reload first), then the
        frame presented (blit and swap)."""
        self.window.poll()
        self.window.damaged = False
        self._player_keys()
        resized = self._follow_window_size()
        now = time.perf_counter()
        previous, self._previous = self._previous, now
        dt = 1.0 / 60.0 if previous is None else min(now - previous, 0.25)  # a stall (a breakpoint) is no jump
        active = self.app.input.active()  # (App.step forgets this frame's input)
        if self.inspector is not None:
            active = self.inspector.wants_frame() or active
            self.inspector.before_step()  # a click picks in the frame it was made on
        first = not self.frame_times
        self.app.step(dt)
        changed = active or resized or bool(self.app.reloaded)
        if changed:
            self._settle = self._settle_frames()
        elif first:  # the passes of the first frame say what they accumulate: the count includes it
            self._settle = max(self._settle, self._settle_frames()) - 1
        else:
            self._settle -= 1
        for name, seconds in self.app.timings.items():
            self.stage_times.setdefault(name, []).append(seconds)
        for name, ms in self.renderer.timings.items():
            self.pass_times.setdefault(name, []).append(ms / 1e3)
        self._present(dt)
        self.window.swap()
        self.frame_times.append(time.perf_counter() - now)
        timeline = self.app.world.timeline
        if len(self.frame_times) % 15 == 0 or (not timeline.playing and timeline.time != self._titled_at):
            self.window.set_title(self._title())
            self._titled_at = timeline.time

    def _present(self, dt: float = 0.0) -> None:
        """Blit the renderer's sRGB output into the window (same size: _follow_window_size ran),
        with the inspector's outline and panels drawn over a copy of it while the overlay shows."""
        source = self._present_fbo
        if self.inspector is not None and self.inspector.visible:
            source = self.inspector.compose(self._present_fbo, dt)
        self.ctx.copy_framebuffer(self.window.screen(self.ctx), source)

    def _follow_window_size(self) -> bool:
        """Resize the renderer to the window's framebuffer; returns whether it changed."""
        size = self.window.framebuffer_size
        if size == self.renderer.size:
            return False
        self.renderer.resize(*size)
        self._present_fbo.release()
        self._present_fbo = self.ctx.framebuffer(color_attachments=[self.renderer.output])
        return True

    # -- keys ---------------------------------------------------------------------------------

    def _player_keys(self) -> None:
        keys = self.app.input
        if keys.key_down("escape"):
            self.window.close()
        if keys.key_down("tab"):
            self.toggle_inspector()
        if keys.key_down("f12"):
            try:
                self.screenshot(None)
            except imageio.OutputError as error:  # a full disk: say so, keep playing
                log.error("screenshot not written: %s", error)
        for key, name in TOGGLES.items():
            if keys.key_down(key):
                self.toggle(name)
        if keys.key_down("v"):
            self.cycle_view(-1 if keys.key("left_shift") or keys.key("right_shift") else 1)
        timeline = self.app.world.timeline
        if keys.key_down("space"):
            timeline.playing = not timeline.playing
            log.info("%s at time code %g", "playing" if timeline.playing else "paused", timeline.time)
        for key, frames in (("left", -1), ("right", 1)):
            if keys.key_down(key):
                timeline.playing = False
                timeline.step(frames)

    def toggle(self, name: str) -> bool | None:
        """Switch effect `name` off or back on for the camera (its settings' ``enabled``; a camera
        without the component gets one, on); returns whether it is now on, or None when the
        pipeline has no such effect."""
        cls = self.renderer.catalog.types.get(name)
        world = self.app.world
        camera = world.active_camera
        if cls is None or not issubclass(cls, Effect) or camera is None:
            log.info("%s: not available in this build", name)
            return None
        current = world.try_component(camera, cls)
        if current is None:
            world.add_component(camera, cls())
            on = True
        else:
            current.enabled = on = not current.enabled
        log.info("%s %s", name, "on" if on else "off")
        return on

    def cycle_view(self, step: int = 1) -> str:
        """Next (or previous) debug view; returns its name."""
        from engine.components.effects import Lighting

        world = self.app.world
        camera = world.active_camera
        lighting = world.try_component(camera, Lighting) if camera is not None else None
        if lighting is None:
            return ""
        views = self.renderer.views
        index = views.index(lighting.view) if lighting.view in views else 0
        lighting.view = views[(index + step) % len(views)]
        log.info("view: %s", lighting.view)
        return lighting.view

    # -- output -------------------------------------------------------------------------------

    def screenshot(self, path: Path | None) -> Path:
        """Write the last frame as PNG to `path`, or next to the scene (else the working folder)."""
        if path is None:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            folder = self.scene_path.parent
            path = folder / f"{self.scene_path.stem}-{stamp}.png"
            if not _writable(folder):
                path = Path.cwd() / path.name
        overlay = self.options.overlay_in_screenshot and self.inspector is not None and self.inspector.visible
        pixels = self.inspector.read_composite() if overlay else self.renderer.read_ldr()
        imageio.write_png(path, pixels)  # atomic; OutputError when it cannot
        log.info("screenshot: %s", path)
        return path

    def _title(self) -> str:
        recent = self.frame_times[-15:]
        frame_ms = 1e3 * statistics.median(recent)
        passes = [f"{name} {1e3 * statistics.median(v[-15:]):.1f}" for name, v in self.pass_times.items()]
        title = f"Speculum - {self.scene_path.name} - {frame_ms:.1f} ms/frame - GPU {', '.join(passes)} ms"
        timeline = self.app.world.timeline
        if timeline.animated:
            state = "" if timeline.playing else " (paused)"
            title = (f"Speculum - {self.scene_path.name} - time {timeline.time:.2f} of "
                     f"{timeline.start:g}..{timeline.end:g}{state} - {frame_ms:.1f} ms/frame - GPU "
                     f"{', '.join(passes)} ms")
        errors = self.renderer.shaders.errors()
        if errors:  # the previous program keeps running; say why the edit is not showing
            title = f"SHADER ERROR {errors[0].splitlines()[0]} - {title}"
        return title

    def _summary(self) -> None:
        if not self.frame_times:
            return
        ms = sorted(1e3 * t for t in self.frame_times)
        lines = [f"{len(ms)} frames: median {statistics.median(ms):.1f} ms, "
                 f"p95 {ms[int(0.95 * (len(ms) - 1))]:.1f} ms, max {ms[-1]:.1f} ms"
                 + (f"; drawn on demand, {self.waits} waits for a change" if self.waits else "")]
        for name, values in self.stage_times.items():
            lines.append(f"  stage {name}: median {1e3 * statistics.median(values):.2f} ms (CPU)")
        for name, values in self.pass_times.items():
            lines.append(f"  pass {name}: median {1e3 * statistics.median(values):.2f} ms (GPU timer query)")
        log.info("%s", "\n".join(lines))

    def close(self) -> None:
        self.reload.stop()
        if self.inspector is not None:
            self.inspector.close()
            self.inspector = None
        self.app.close()
        self._present_fbo.release()
        self.renderer.release()
        self.window.destroy()


def _writable(folder: Path) -> bool:
    import os

    return os.access(folder, os.W_OK)


def play(options: PlayOptions) -> int:
    """Open the window and run; raises NoDisplayError (with the xvfb-run hint) when there is no screen."""
    return Player(options).run()
