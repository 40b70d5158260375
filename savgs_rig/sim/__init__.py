"""The two simulators, each producing a ``trace.Trace``.

Owns: ``linear`` (the exact-ZOH linear virtual experiment), ``rig`` (the MuJoCo
rig), ``trace`` (the time series both return).
May import: ``control``, ``hardware``, ``model``, ``vehicle`` and below.
"""
