"""Control: what the controller is and how it reaches the link.

Owns: ``design`` (the typed design spec and its synthesis), ``synthesis`` (LQR,
filter-aware LQR), ``batched`` (the one LQR/Riccati/Lyapunov engine, single and
batched), ``weight_grids`` (the carpets on it), ``savgs_block`` (Fig. 3.16: u*/Gamma,
range, low pass), ``link_drive`` (controller + block + actuator, per control step),
``qp_model`` (the QP's discrete prediction model: plant + link, ideal or hobby servo),
``horizon_qp`` (the sparse QP over a horizon, OSQP), ``mpc`` (the receding-horizon controller).
May import: ``hardware``, ``model``, ``vehicle`` and below.
"""
