"""Timeline: the play head over a USD stage's time codes.

A USD stage says where its animation starts and ends (``startTimeCode``, ``endTimeCode``) and how
many time codes make a second (``timeCodesPerSecond``, default 24). Every World has one Timeline
(``World.timeline``); the AnimationSystem (engine/systems/animation.py) advances it by each frame's
seconds while it plays and samples the stage's time-varying values at its ``time``. Scripts read it
(``Script.time_code``) and may drive it: :meth:`seek`, :meth:`step`, ``playing = False``; what a
script sets this frame is sampled at the start of the next, which shows exactly the time code asked
for (animation runs before scripts, so that scripts see this frame's animated pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(slots=True)
class Timeline:
    """start, end: the stage's time-code range (end >= start); rate: time codes per second;
    time: where the play head is (a time code, fractional between samples); playing: whether frames
    advance it; loop: past the end it wraps to the start (``speculum play``); otherwise it goes on
    past the end (``speculum render`` renders the time codes it is asked for: USD holds a value
    before its first sample and after its last). animated: whether the scene has anything
    time-varying (set by the AnimationSystem; a still scene's timeline still moves)."""

    start: float = 0.0
    end: float = 0.0
    rate: float = 24.0
    time: float = 0.0
    playing: bool = True
    loop: bool = False
    animated: bool = False
    _hold: bool = field(default=False, repr=False)

    @property
    def length(self) -> float:
        """Time codes from start to end."""
        return self.end - self.start

    def advance(self, seconds: float) -> None:
        """Move the play head by `seconds` of wall time at `rate`, when playing; the first advance
        after a seek or a step stays where it put the head (that frame shows the time asked for)."""
        if self._hold:
            self._hold = False
            return
        if self.playing:
            self._place(self.time + seconds * self.rate)

    def step(self, frames: int = 1) -> None:
        """Move by whole time codes (the player's left and right keys), whether playing or not."""
        self._place(math.floor(self.time + 1e-9) + frames if frames > 0 else math.ceil(self.time - 1e-9) + frames)
        self._hold = True

    def seek(self, time: float) -> None:
        """Put the play head at time code `time` (wrapped into the range when looping)."""
        self._place(float(time))
        self._hold = True

    def _place(self, time: float) -> None:
        if not math.isfinite(time):
            return
        if self.loop and self.length > 0:
            span = self.length + 1.0  # the last time code is shown for a whole code before the wrap
            if time >= self.end + 1.0 or time < self.start:
                time = self.start + (time - self.start) % span
        self.time = time
