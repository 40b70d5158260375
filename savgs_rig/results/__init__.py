"""What a run reports and how it is written.

Owns: ``metrics`` (rms, PC, constraints, lift-off, end stops: each quantity once),
``summary`` (typed summary sections, schema), ``verdict`` (passive-vs-active
checks), ``outputs`` (atomic commit of output folders), ``recording`` and
``recording_reader`` (Rerun files), ``report`` (kinematics report and maps).
May import: ``sim``, ``control``, ``hardware``, ``model``, ``vehicle`` and below.
"""
