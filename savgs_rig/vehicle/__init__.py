"""The vehicle: configurations C1 and C2 (thesis Tables 2.1, 2.2, 3.1, SPEC section 2)
as data files, a user's vehicle file, and the planar kinematics of the corner (hard
points, installation ratio R, the link's transmission Gamma, k_eq, c_eq, free length,
equilibrium, end stops).

Owns: ``data/`` (c1.yaml, c2.yaml: the shipped vehicles, package data), ``schema``
(a vehicle file's fields, validated), ``configuration`` (typed data, SI units; the
shipped C1, C2), ``files`` (a user's vehicle file: loaded, geometry checked),
``kinematics`` (closed-form maths).
May import: ``savgs_rig.errors``, ``savgs_rig.paths``, ``savgs_rig.yaml_input``.
"""
