"""Control: what the controller is and how it reaches the link.

Owns: ``design`` (the typed design spec and its synthesis), ``synthesis`` (LQR,
filter-aware LQR), ``batched`` (the one LQR/Riccati/Lyapunov engine, single and
batched), ``weight_grids`` (the carpets on it), ``savgs_block`` (Fig. 3.16: u*/Gamma,
range, low pass), ``link_drive`` (controller + block + actuator, per control step).
May import: ``hardware``, ``model``, ``vehicle`` and below.
"""
