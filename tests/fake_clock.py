"""A deterministic timer for the MPC's overrun rule (shared by the MPC tests)."""

from __future__ import annotations


class Clock:
    """Each call advances by ``tick`` seconds."""

    def __init__(self, tick):
        self.t, self.tick = 0.0, tick

    def __call__(self):
        self.t += self.tick
        return self.t


class SlowCalls:
    """A solve "takes" ``tick`` seconds, ``slow`` on the listed calls (1-based; the timer
    is read twice per call, before and after the solve)."""

    def __init__(self, tick, slow, calls):
        self.t, self.tick, self.slow, self.calls, self.reads = 0.0, tick, slow, set(calls), 0

    def __call__(self):
        self.reads += 1
        call = (self.reads + 1) // 2
        if self.reads % 2 == 0:
            self.t += self.slow if call in self.calls else self.tick
        return self.t
