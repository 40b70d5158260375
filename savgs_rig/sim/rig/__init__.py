"""The MuJoCo rig, generated from the vehicle tables.

Owns: ``builder`` (MjSpec model), ``meshes`` (STL parts), ``generate`` (models/ and
meshes/), ``loop`` (equilibrium, stepping, the Trace), ``control`` (the LQR's seat in
the loop).
May import: ``sim.trace``, ``control``, ``hardware``, ``model``, ``vehicle`` and below.
"""
