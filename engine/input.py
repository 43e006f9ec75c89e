"""Input: the keyboard, mouse and scroll state of one frame, as plain data that scripts read.

The player fills one :class:`Input` from its window's events between frames; ``App.step`` clears the
per-frame parts (what went down or up, the mouse delta, the scroll) after the frame, so a script sees
in ``update(dt)`` exactly what happened since the previous frame. Headless (``speculum render``,
tests) nothing fills it: nothing is held, the deltas are zero.

Names:

- keys: glfw's ``KEY_*`` constant names without ``KEY_``, lowercased: ``"w"``, ``"a"``, ``"1"``,
  ``"space"``, ``"escape"``, ``"left_shift"``, ``"right_control"``, ``"up"``, ``"f1"``.
- mouse buttons: ``"left"``, ``"right"``, ``"middle"``.

Units: the mouse position is in window pixels from the top-left corner, y growing downwards (as
glfw reports it); the mouse delta is in pixels since the previous frame; the scroll is in wheel
steps (glfw's offsets) since the previous frame, y > 0 when the wheel turns away from the user.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pyglm import glm


@dataclass(slots=True)
class Input:
    """One frame's input state.

    keys_held / buttons_held: down now. keys_pressed / buttons_pressed: went down since the previous
    frame (a key pressed and released within one frame is in both pressed and released, not held).
    keys_released / buttons_released: went up since the previous frame.
    mouse_position: (2,) pixels from the window's top-left corner. mouse_delta: (2,) pixels moved
    since the previous frame. scroll: (2,) wheel steps since the previous frame (x: horizontal).
    """

    keys_held: set[str] = field(default_factory=set)
    keys_pressed: set[str] = field(default_factory=set)
    keys_released: set[str] = field(default_factory=set)
    buttons_held: set[str] = field(default_factory=set)
    buttons_pressed: set[str] = field(default_factory=set)
    buttons_released: set[str] = field(default_factory=set)
    mouse_position: glm.vec2 = field(default_factory=glm.vec2)
    mouse_delta: glm.vec2 = field(default_factory=glm.vec2)
    scroll: glm.vec2 = field(default_factory=glm.vec2)

    # -- reading (Unity's GetKey / GetKeyDown / GetKeyUp) ----------------------------------------

    def key(self, name: str) -> bool:
        """Whether key `name` is held down now."""
        return name in self.keys_held

    def key_down(self, name: str) -> bool:
        """Whether key `name` went down since the previous frame."""
        return name in self.keys_pressed

    def key_up(self, name: str) -> bool:
        """Whether key `name` went up since the previous frame."""
        return name in self.keys_released

    def button(self, name: str) -> bool:
        """Whether mouse button `name` is held down now."""
        return name in self.buttons_held

    def button_down(self, name: str) -> bool:
        return name in self.buttons_pressed

    def button_up(self, name: str) -> bool:
        return name in self.buttons_released

    def active(self) -> bool:
        """Whether anything happened this frame or is held now: a key or button down, pressed or
        released, the mouse moved, the wheel turned (the player renders on demand while not)."""
        return bool(
            self.keys_held or self.keys_pressed or self.keys_released
            or self.buttons_held or self.buttons_pressed or self.buttons_released
            or self.mouse_delta.x or self.mouse_delta.y or self.scroll.x or self.scroll.y
        )

    # -- filling (the player, or a test) ------------------------------------------------------

    def press(self, key: str) -> None:
        self.keys_held.add(key)
        self.keys_pressed.add(key)

    def release(self, key: str) -> None:
        self.keys_held.discard(key)
        self.keys_released.add(key)

    def press_button(self, button: str) -> None:
        self.buttons_held.add(button)
        self.buttons_pressed.add(button)

    def release_button(self, button: str) -> None:
        self.buttons_held.discard(button)
        self.buttons_released.add(button)

    def move_mouse(self, x: float, y: float) -> None:
        """The cursor is now at (x, y) pixels; the delta accumulates the move."""
        position = glm.vec2(x, y)
        self.mouse_delta += position - self.mouse_position
        self.mouse_position = position

    def scroll_by(self, dx: float, dy: float) -> None:
        self.scroll += glm.vec2(dx, dy)

    def next_frame(self) -> None:
        """Forget what happened this frame (pressed, released, mouse delta, scroll); keep what is held."""
        self.keys_pressed.clear()
        self.keys_released.clear()
        self.buttons_pressed.clear()
        self.buttons_released.clear()
        self.mouse_delta = glm.vec2()
        self.scroll = glm.vec2()
