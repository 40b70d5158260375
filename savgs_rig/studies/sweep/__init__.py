"""Sweeps of LQR weights, filter bandwidth and geometry (SPEC sections 4, 5 and 7).

Three studies on the energy-equivalent linear model through the linearised SAVGS
block, each returning a JSON-ready dict and (with ``out_dir``) writing
``sweep.json``, ``sweep.csv`` and PNG plots:

``weights`` (:func:`sweep_weights`)
    A carpet over two of (r1, r2, r3) at a fixed third: the thesis's linear
    carpet (highway, r1 = 1, r2 and r3 over decades) and its multibody carpet
    (bump, r2 = 1, r1 1e-10..1e-3, r3 10..1e6).
``bandwidth`` (:func:`sweep_bandwidth`)
    The filter cut-off f_c (default 0.1..5 Hz, 25 log-spaced points) at the
    scenario's weights, with the loop's poles.
``geometry`` (:func:`sweep_geometry`)
    One geometry field of the configuration over given values: Gamma, R, k_eq,
    c_eq, strut free length, passive and active statistics, and the best comfort
    a small weight carpet finds within the link actuator's speed.

Statistics. On the highway (white road velocity of intensity V, eq. 3.66) every
number is exact: the stationary covariance of each closed loop from a Lyapunov
equation, batched over all designs of a sweep (:func:`control.batched.batch_lqr` and
its Kronecker Lyapunov solve ``batch_lyapunov``); ``nrms_*`` are rms / sqrt(V) (the thesis's
normalised rms), ``rms_*`` the rms at the scenario's V. The link speed's "peak"
on the highway is its 3-sigma value (the 99.7 % rule the thesis applies to its
constraints). On the bump every design is simulated as :func:`control.batched.bump_grid`
does (exact first-order-hold discretisation at the scenario's timestep, rms over
the whole run as the thesis's 8 s bump runs, peaks as they occur), all designs of
a sweep in one batched loop; the passive rig is the same loop with no command.

Speed (2-core machine under load): a 50 x 50 highway carpet 0.5 s (plant LQR) to
0.7-1.2 s (filter-aware), a 50 x 50 bump carpet 2.4-2.7 s, a 20-point geometry
sweep with its 12 x 12 carpets 1.6-2 s (highway) and 2-3 s (bump); the plots
add 0.5-2 s. ``savgs-rig bench sweep`` (:mod:`savgs_rig.bench.sweep`) measures them.

Design. ``lqr`` is the thesis's plant LQR (:func:`savgs_rig.control.synthesis.design_lqr`,
regularised as the scenario says) closed through the filter
(:func:`savgs_rig.model.linear_model.augmented_loop`); ``lqr_filter_aware`` is
:func:`savgs_rig.control.synthesis.filter_aware_lqr` (the filter inside the design).
Both are solved for a whole grid at once from the stable invariant subspace of
the Hamiltonian; a point whose solution fails its check (Riccati residual,
closed-loop stability) is recomputed with the synthesis module's own function.

Link limits (SPEC section 4): a design whose link speed peak exceeds the MG996R's
no-load speed (:class:`savgs_rig.hardware.actuators.ServoMG996R`, 6.16 rad/s at 4.8 V) is
marked ``over_speed``; ``feasible`` also needs a stable loop, tyre deflection
rms not worse than passive (SPEC section 5: the passive rig itself breaks y3_max
on the highway), the body-to-wheel travel inside the rattle space (rms <=
y2_max / 3; "not worse than passive" would rule SAVGS out, its stroke adds to the
travel), the link torque under the stall torque and the link (on the bump also
its commanded angle, which the filter lets swing far wider) inside the link
range (:data:`FEASIBLE_MEANS`). The trade-off between comfort, road holding and
link speed is the result.

The link torque is T_SL = F* Gamma (eq. 3.3 with eq. 3.24; :mod:`savgs_rig.hardware.link_load`)
with F* = m_s g - k_eq x1 - c_eq dx1 at constant Gamma (the linearisation):
the static preload m_s g Gamma plus a Gaussian part, so its rms, the 3-sigma
peak and the power's mean and rms (Isserlis) follow from the covariance too.

Every sweep uses the linear model whatever the scenario's ``model`` says (a
multibody sweep would take minutes per point).

Modules (imports run down this list; none imports the package itself):

``settings``   constants, checked inputs (:func:`parse_values`), the scenario's setting
``designs``    batched gains (plant LQR via ``control.batched``; filter-aware here)
``loops``      closed filtered loops of many designs, the neutral-mode quotient
``highway``    exact white-noise statistics (batched Lyapunov)
``bump``       the batched first-order-hold simulation under the cam bump
``judge``      passive references, PC, the speed mark and the feasibility verdict
``tables``     rows, units and the header of a result
``weights``, ``bandwidth``, ``geometry``   the three sweeps; ``kinds`` runs one by name
``outputs``    sweep.json, sweep.csv and the PNGs (``plots``), written as a set
``cli``        ``savgs-rig sweep`` (arguments, checks, command); ``format`` its table

The sweep engine (``savgs-rig sweep SWEEP.yaml``: any scenario field, either model,
each point a run as ``savgs-rig run`` makes it):

``sweep_file`` the sweep file (base, set, axes as lists or lin/log ranges, grid|zip)
``points``     the axes expanded and every point resolved and validated up front
``point_run``  one point run (the function the executors call), failures recorded
``cache``      the cache keyed by the resolved scenario and the package's code hash
``executors``  serial, the local process pool, Dask (a scheduler or a LocalCluster)
``table``      the summary flattened into columns; results.csv, .parquet, sweep.json
``engine``     the whole: resolve, serve from the cache, run the rest, write the table
"""

from __future__ import annotations

# The public names load their module on first use (PEP 562): ``savgs-rig`` builds the
# sweep's argument parser at every start, and the numerics pull in python-control.
_WHERE = {
    "SweepError": "savgs_rig.errors",
    "sweep_bandwidth": "savgs_rig.studies.sweep.bandwidth",
    "add_arguments": "savgs_rig.studies.sweep.cli",
    "command": "savgs_rig.studies.sweep.cli",
    "options_from_args": "savgs_rig.studies.sweep.cli",
    "format_result": "savgs_rig.studies.sweep.format",
    "sweep_geometry": "savgs_rig.studies.sweep.geometry",
    "run_sweep": "savgs_rig.studies.sweep.kinds",
    "write_outputs": "savgs_rig.studies.sweep.outputs",
    **{name: "savgs_rig.studies.sweep.settings" for name in (
        "DEFAULT_CARPETS", "DEFAULT_CUTOFFS_HZ", "DESIGNS", "GEOMETRY_FIELDS", "KINDS",
        "MAX_AXIS_POINTS", "MAX_GEOMETRY_POINTS", "SCHEMA", "WEIGHT_NAMES", "parse_values")},
    "FEASIBLE_MEANS": "savgs_rig.studies.sweep.tables",
    "MODEL_NOTE": "savgs_rig.studies.sweep.tables",
    "sweep_weights": "savgs_rig.studies.sweep.weights",
}


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_WHERE[name]), name)


__all__ = [
    "DEFAULT_CARPETS", "DEFAULT_CUTOFFS_HZ", "DESIGNS", "FEASIBLE_MEANS", "GEOMETRY_FIELDS",
    "KINDS", "MAX_AXIS_POINTS", "MAX_GEOMETRY_POINTS", "MODEL_NOTE", "SCHEMA", "WEIGHT_NAMES",
    "SweepError", "add_arguments", "command", "format_result", "options_from_args",
    "parse_values", "run_sweep", "sweep_bandwidth", "sweep_geometry", "sweep_weights",
    "write_outputs",
]
