"""The vehicle: configurations C1 and C2 (thesis Tables 2.1, 2.2, 3.1, SPEC section 2)
and the planar kinematics of the corner (hard points, installation ratio R, the
link's transmission Gamma, k_eq, c_eq, free length, equilibrium, end stops).

Owns: ``configuration`` (typed data, SI units), ``kinematics`` (closed-form maths).
May import: ``savgs_rig.errors``, ``savgs_rig.paths``.
"""
