"""Time-domain simulation of the energy-equivalent linear model with the controller
in the loop: the thesis's linear virtual experiment (its Simulink model).

Plant: eq. 3.45-3.46, extended by the absolute displacements z_s and z_u, and
discretised exactly for inputs held over a step (zero-order hold). Each control
step: u* = -K x (or the filter-aware law), the SAVGS block (Gamma(alpha), range,
low pass, end stops), the link actuator, then u = Gamma(alpha) * dalpha is
applied over the next step. The road velocity over a step is the exact mean
(z_r(t_k+1) - z_r(t_k))/dt, so the tyre deflection stays consistent with z_r.
"""

from __future__ import annotations

import time

import numpy as np

from savgs_rig.control.design import DesignSpec, DriveSpec, design_for
from savgs_rig.model import plant
from savgs_rig.model.lti import zoh
from savgs_rig.sim.trace import Trace
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import G_ACC


def extended_plant(lm: plant.LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous A6, B_u6, B_w6 over s = [x1, x2, dz_s, dz_u, z_s, z_u]."""
    A = np.zeros((6, 6))
    A[:4, :4] = lm.A
    A[4, 2] = 1.0
    A[5, 3] = 1.0
    return A, np.concatenate([lm.B_u, [0, 0]]), np.concatenate([lm.B_w, [0, 0]])


def discretise_extended(lm: plant.LinearModel, dt: float):
    """Exact ZOH discretisation of :func:`extended_plant` [dt in s]."""
    A, Bu, Bw = extended_plant(lm)
    Ad, Bd = zoh(A, np.column_stack([Bu, Bw]), dt)
    return Ad, Bd[:, 0].copy(), Bd[:, 1].copy()


def end_stops(cfg, susp_defl, link_angle=None) -> tuple[np.ndarray, np.ndarray]:
    """Where the rig's end stops would be reached, from a linear run's deflection.

    The linear model has no stops; this maps its body-to-wheel travel onto the
    true geometry and checks the stop positions the rig is built with
    (``vehicle.kinematics.end_stops``: strut compression stop at the length at the
    thesis's maximum-deflection arm angle, extension stop l_SD0 above it; lower-arm
    travel from that angle to its mirror about equilibrium). The mapping:

    - the wheel centre moves relative to the chassis by z_u - z_s = -susp_defl, so
      the lower-arm angle a solves I_z(a) = I_z(alpha_la_eq) - susp_defl (eq. 3.17,
      ``kinematics.wheel_z``, inverted on a table; I_z falls as a grows);
    - the strut length is |F(d) - E(a)| (eq. 3.9-3.11) with d the link angle
      (nominal when passive).

    Parameters
    ----------
    cfg : Configuration
    susp_defl : array
        Body-to-wheel travel z_s - z_u from the static equilibrium [m].
    link_angle : array or None
        Link rotation from the minimal state [rad]; None: nominal.

    Returns
    -------
    strut_stop, arm_stop : bool arrays
        The strut at or beyond an end of its stroke; the lower arm at or beyond an
        end of its travel.
    """
    lay = kin.end_stops(cfg)
    lo, hi = lay.arm_range  # relative to alpha_la_eq
    a_eq = cfg.alpha_la_eq
    grid = a_eq + np.linspace(1.05 * lo, 1.05 * hi, 2001)
    iz = kin.wheel_z(cfg, grid) - kin.wheel_z(cfg, a_eq)
    order = np.argsort(iz)
    target = -np.asarray(susp_defl, dtype=float)
    a = np.interp(target, iz[order], grid[order])  # clamped beyond 1.05x the travel
    # Beyond the table the arm is past its stop whatever the clamp says.
    outside = (target < iz.min()) | (target > iz.max())
    arm_stop = outside | (a <= a_eq + lo) | (a >= a_eq + hi)
    d = cfg.nominal_link if link_angle is None else np.asarray(link_angle, dtype=float)
    length = kin.strut_length(cfg, a, d)
    strut_stop = outside | (length <= lay.strut_min) | (length >= lay.strut_max)
    return strut_stop, arm_stop


def _estimated_control(drive, feed, lm: plant.LinearModel, stroke_at, road_w):
    """The control call through the sensors and the estimator: (x, step, k) -> u.

    The wheel acceleration A[3] x + B_u[3] u + B_w[3] w sees the road velocity
    ``road_w[k]`` of the physics step starting at the sample (k), as the rig's does.
    """
    a2, b2 = lm.A[2].tolist(), float(lm.B_u[2])
    a3, b3, bw3 = lm.A[3].tolist(), float(lm.B_u[3]), float(lm.B_w[3])
    last = [0.0]  # the input held before this call [m/s]
    n_w = len(road_w)

    def control(x, step: int, k: int) -> float:
        acc = a2[0] * x[0] + a2[1] * x[1] + a2[2] * x[2] + a2[3] * x[3] + b2 * last[0]
        w = float(road_w[min(k, n_w - 1)])
        wacc = (a3[0] * x[0] + a3[1] * x[1] + a3[2] * x[2] + a3[3] * x[3] + b3 * last[0]
                + bw3 * w)
        angle = drive.link_angle
        u = drive.step(feed.state(x, acc, x[0] + stroke_at(angle), angle, wacc), step)
        feed.applied(drive.commanded_u)
        last[0] = u
        return u

    return control


def _trace(cfg, lm, t, z_r, w, S, U) -> Trace:
    """The Trace of a linear run from its states S (n+1, 6) and held inputs U (n+1,)."""
    x1, x2, dz_s, dz_u, z_s, z_u = S.T
    acc = S[:, :4] @ lm.A[2] + lm.B_u[2] * U
    f_static = (cfg.m_s + cfg.m_u) * G_ACC
    dz_r = np.concatenate([w, w[-1:]])
    tyre_force = f_static - cfg.k_t * x2 - cfg.c_t * (dz_u - dz_r)
    return Trace(t=t, z_r=z_r, dz_r=dz_r, z_s=z_s, z_u=z_u, dz_s=dz_s, dz_u=dz_u,
                 body_acc=acc, susp_defl=z_s - z_u, strut_defl=x1, tyre_defl=x2,
                 tyre_force=tyre_force, tyre_static_force=f_static)


def simulate_input(cfg, road, u, *, duration: float, timestep: float, k_eq_form: str,
                   link_angle=None, link_speed=None) -> Trace:
    """The linear model driven open loop by a given input sequence; returns a Trace.

    The same exact discretisation as :func:`simulate_linear` (u held over each step).

    Parameters
    ----------
    u : array, shape (n,)
        Equivalent actuator speed u = dz_s - dz_a over each step [m/s]; n steps of
        ``timestep`` make ``duration``. The last sample holds the last step's u.
    link_angle, link_speed : array, shape (n + 1,), optional
        The link's rotation from the minimal state [rad] and speed [rad/s] that
        produced ``u``, stored in the Trace (and used for the end-stop map).
    """
    dt = timestep
    n = int(round(duration / dt))
    u = np.asarray(u, dtype=float)
    if u.shape != (n,):
        raise ValueError(f"input sequence must have {n} steps, found shape {u.shape}")
    t = np.arange(n + 1) * dt
    z_r = np.asarray(road.height(t), dtype=float)
    w = np.diff(z_r) / dt
    lm = plant.build_linear_model(cfg, k_eq_form=k_eq_form)
    Ad, Bud, Bwd = discretise_extended(lm, dt)
    S = np.empty((n + 1, 6))
    s = np.zeros(6)
    for k in range(n):
        S[k] = s
        s = Ad @ s + Bud * u[k] + Bwd * w[k]
    S[n] = s
    U = np.concatenate([u, u[-1:]])
    trace = _trace(cfg, lm, t, z_r, w, S, U)
    trace.u = U
    if link_angle is not None:
        trace.link_angle = np.asarray(link_angle, dtype=float)
    if link_speed is not None:
        trace.link_speed = np.asarray(link_speed, dtype=float)
    trace.strut_stop, trace.arm_stop = end_stops(cfg, trace.susp_defl, trace.link_angle)
    trace.diagnostics = {"steps": n, "model": "linear", "k_eq_form": lm.k_eq_form,
                         "input": "open loop (a given sequence)"}
    return trace


def simulate_linear(cfg, road, *, duration: float, timestep: float, k_eq_form: str,
                    design_spec: DesignSpec, drive_spec: DriveSpec | None = None,
                    control_dt: float | None = None, state_spec=None) -> Trace:
    """Simulate the linear equivalent model over ``road``; returns a Trace.

    Parameters
    ----------
    cfg : Configuration
    road : roads object  ``height(t)`` [m].
    duration, timestep : float  Run length and step [s].
    k_eq_form : {"simple", "full"}  Equivalent stiffness of the plant (SPEC section 2).
    design_spec : DesignSpec  The controller design ("passive": none).
    drive_spec : DriveSpec, optional  The link drive (needed when not passive).
    control_dt : float, optional  Control period [s], a multiple of ``timestep``.
    state_spec : control.state_feed.StateSpec, optional  The controller's state source
        (None: the exact state). Estimated: the sensors read the body acceleration
        A[2] x + B_u[2] u (u the input held before the control call), the travel
        x1 + stroke(alpha) (the link's stroke at its angle, so that ideal sensors give
        x1 exactly), the link angle and, with a wheel accelerometer, A[3] x + B_u[3] u
        + B_w[3] w (w the road velocity of the step starting at the sample).
    """
    from savgs_rig.control.link_drive import LinkDrive
    from savgs_rig.control.state_feed import make_state_feed

    dt = timestep
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    z_r = np.asarray(road.height(t), dtype=float)
    w = np.diff(z_r) / dt  # exact mean road velocity over each step
    lm = plant.build_linear_model(cfg, k_eq_form=k_eq_form)
    Ad, Bud, Bwd = discretise_extended(lm, dt)
    design = design_for(design_spec, lm)

    s = np.zeros(6)
    S = np.empty((n + 1, 6))
    U = np.zeros(n + 1)
    t0 = time.perf_counter()
    if design is None:
        for k in range(n):
            S[k] = s
            s = Ad @ s + Bwd * w[k]
        S[n] = s
        drive = None
    else:
        # Control every m physics steps (Scenario.control_dt, the rig's rule too),
        # u held in between, as on the rig.
        m = max(1, int(round((control_dt or dt) / dt)))
        drive = LinkDrive(drive_spec, cfg, design, lm, m * dt, road=road)
        feed = make_state_feed(state_spec, lm, m * dt, kin.stroke_table(cfg).at, lm.gamma)
        if feed.estimating:
            est = _estimated_control(drive, feed, lm, kin.stroke_table(cfg).at, w)
        else:
            est, control = None, drive.step
        u = 0.0
        for k in range(n):
            S[k] = s
            if k % m == 0:
                u = control(s[:4], k // m) if est is None else est(s[:4], k // m, k)
            U[k] = u
            s = Ad @ s + Bud * u + Bwd * w[k]
        S[n] = s
        if n % m == 0:
            U[n] = control(s[:4], n // m + 1) if est is None else est(s[:4], n // m + 1, n)
        else:
            U[n] = u
    wall = time.perf_counter() - t0

    trace = _trace(cfg, lm, t, z_r, w, S, U)
    diag = {"steps": n, "wall_s": wall, "model": "linear", "k_eq_form": lm.k_eq_form,
            "k_eq_N_per_m": lm.k_eq, "c_eq_Ns_per_m": lm.c_eq,
            "gamma_nominal_m_per_rad": kin.gamma(cfg, cfg.alpha_la_eq, cfg.nominal_link)}
    if drive is not None:
        rows = len(drive.arrays()["u_star"])
        drive.fill(trace, U, index=np.minimum(np.arange(n + 1) // m, rows - 1))
        diag.update(drive.diagnostics())
        if feed.estimating:
            diag["estimator"] = feed.report()
    trace.strut_stop, trace.arm_stop = end_stops(cfg, trace.susp_defl, trace.link_angle)
    trace.diagnostics = diag
    return trace
