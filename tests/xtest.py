"""Real X input for the player tests: pointer moves, button clicks and key presses sent to the X
server (Xvfb) with the XTEST extension (libXtst, through ctypes), so that they reach the glfw
window the way a user's do."""

from __future__ import annotations

import ctypes
import ctypes.util
import time
from typing import Any

#: X keysyms of the keys the tests press.
KEYSYMS = {"tab": 0xFF09, "control": 0xFFE3, "z": 0x007A, "s": 0x0073}


def available() -> bool:
    return ctypes.util.find_library("Xtst") is not None and ctypes.util.find_library("X11") is not None


class XTest:
    """A connection to the X display of $DISPLAY that fakes input."""

    def __init__(self) -> None:
        self.x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
        self.xtst = ctypes.CDLL(ctypes.util.find_library("Xtst") or "libXtst.so.6")
        self.x11.XOpenDisplay.restype = ctypes.c_void_p
        self.x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        self.display = self.x11.XOpenDisplay(None)
        if not self.display:
            raise RuntimeError("no X display")
        for name in ("XFlush", "XCloseDisplay"):
            getattr(self.x11, name).argtypes = [ctypes.c_void_p]
        self.x11.XSync.argtypes = [ctypes.c_void_p, ctypes.c_int]
        self.x11.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
        self.xtst.XTestFakeMotionEvent.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                                   ctypes.c_ulong]
        self.xtst.XTestFakeButtonEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
        self.xtst.XTestFakeKeyEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]

    def _sync(self) -> None:
        self.x11.XSync(self.display, 0)
        time.sleep(0.02)  # the server hands the events to the window's connection

    def move(self, x: float, y: float) -> None:
        """The pointer to screen pixel (x, y)."""
        self.xtst.XTestFakeMotionEvent(self.display, -1, int(round(x)), int(round(y)), 0)
        self._sync()

    def click(self, x: float, y: float, button: int = 1) -> None:
        """Move to (x, y), press and release `button` (1: left)."""
        self.move(x, y)
        self.xtst.XTestFakeButtonEvent(self.display, button, 1, 0)
        self._sync()
        self.xtst.XTestFakeButtonEvent(self.display, button, 0, 0)
        self._sync()

    def key(self, name: str, *, hold: str | None = None) -> None:
        """Press and release key `name` (KEYSYMS, or a lowercase letter or digit), with `hold` held
        down meanwhile."""
        codes = [self.x11.XKeysymToKeycode(self.display, KEYSYMS[k]) for k in ([hold] if hold else [])]
        code = self.x11.XKeysymToKeycode(self.display, KEYSYMS.get(name) or ord(name))
        for c in codes:
            self.xtst.XTestFakeKeyEvent(self.display, c, 1, 0)
        self.xtst.XTestFakeKeyEvent(self.display, code, 1, 0)
        self._sync()
        self.xtst.XTestFakeKeyEvent(self.display, code, 0, 0)
        for c in codes:
            self.xtst.XTestFakeKeyEvent(self.display, c, 0, 0)
        self._sync()

    def type(self, text: str) -> None:
        """Type lowercase letters and digits."""
        for c in text:
            self.key(c)

    def close(self) -> None:
        self.x11.XCloseDisplay(self.display)


def window_origin(handle: Any) -> tuple[int, int]:
    """Screen position of a glfw window's content area."""
    import glfw

    x, y = glfw.get_window_pos(handle)
    return int(x), int(y)
