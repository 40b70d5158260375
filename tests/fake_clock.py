"""A deterministic timer for the MPC's overrun rule (shared by the MPC tests)."""

from __future__ import annotations


class Clock:
    """Each call advances by ``tick`` seconds."""

    def __init__(self, tick):
        self.t, self.tick = 0.0, tick

    def __call__(self):
        self.t += self.tick
        return self.t
