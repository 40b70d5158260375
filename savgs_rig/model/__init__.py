"""The energy-equivalent linear quarter car and its inputs.

Owns: ``linear_model`` (eq. 3.45-3.46, its closed loops, exact white-noise
statistics), ``roads`` (cam bump, white-noise highway, sine; the cam's exact profile).
May import: ``vehicle`` and the modules below it.
"""
