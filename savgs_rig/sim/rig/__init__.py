"""The MuJoCo rig, generated from the vehicle tables.

Owns: ``layout`` (masses, world layout, the link angle <-> hinge conversion),
``builder`` (MjSpec model), ``statics`` (the free length that holds the build pose),
``meshes`` (STL parts), ``generate`` (models/ and meshes/), ``equilibrium`` (settle,
linearise), ``loop`` (the stepping loop) with its parts ``exciter`` (the road's
kinematic drive), ``feedback`` (measurement and link command), ``sampling`` (sensor
rows and poses), ``checks`` (divergence, MuJoCo warnings) and ``assembly`` (the
Trace and its RigDiagnostics), ``control`` (the LQR's seat in the loop).
May import: ``sim.trace``, ``control``, ``hardware``, ``model``, ``vehicle`` and below.
"""
