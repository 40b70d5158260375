"""`savgs-rig kinematics`: the quantities of thesis section 3.1 for one configuration,
and the maps it drew (Fig. 3.9-3.14) as CSV tables and PNG plots."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import CONFIGURATIONS, Configuration


def kinematics_report(cfg: Configuration) -> dict:
    """JSON-ready quantities, keys named after the quantity with SI units."""
    from savgs_rig.model import linear_model as lm_mod

    a_eq, d_nom = cfg.alpha_la_eq, cfg.nominal_link
    a_st = cfg.alpha_la_static
    l0 = kin.strut_free_length(cfg)
    lm = lm_mod.build_linear_model(cfg)
    arm = np.linspace(a_st, cfg.alpha_la_max_defl, 11)
    wheel = [kin.wheel_centre(cfg, a) for a in arm]
    return {
        "configuration": cfg.name,
        "lower_arm_angle_equilibrium_rad": a_eq,
        "lower_arm_angle_static_thesis_rad": a_st,
        "link_nominal_rad": d_nom,
        "gamma_m_per_rad": kin.gamma(cfg, a_eq, d_nom),
        "gamma_at_thesis_static_m_per_rad": kin.gamma(cfg, a_st, d_nom),
        "installation_ratio": kin.installation_ratio(cfg, a_eq, d_nom),
        "k_eq_N_per_m": kin.k_eq_simple(cfg, a_eq, d_nom),
        "k_eq_full_N_per_m": kin.k_eq_full(cfg, a_eq, d_nom),
        "c_eq_Ns_per_m": kin.c_eq(cfg, a_eq, d_nom),
        "strut_free_length_m": l0,
        "strut_length_equilibrium_m": kin.strut_length(cfg, a_eq, d_nom),
        "static_strut_force_N": kin.static_strut_force(cfg, a_eq, d_nom),
        "lower_arm_angle_equilibrium_link_minimal_rad": kin.equilibrium_arm_angle(cfg, 0.0),
        "gamma_polynomial_mm_per_rad": kin.fit_gamma_polynomial(cfg).tolist(),
        # The thesis printed its polynomial for its own C1 and C2 only.
        "gamma_polynomial_thesis_mm_per_rad": (
            kin.THESIS_GAMMA_POLYNOMIAL[cfg.name].tolist()
            if CONFIGURATIONS.get(cfg.name) == cfg else None),
        "wheel_travel": {
            "lower_arm_angle_rad": arm.tolist(),
            "wheel_centre_y_m": [float(w[0]) for w in wheel],
            "wheel_centre_z_m": [float(w[1]) for w in wheel],
            "knuckle_angle_rad": [kin.knuckle_angle(cfg, a) for a in arm],
        },
        "A": lm.A.tolist(),
        "B_u": lm.B_u.tolist(),
        "B_w": lm.B_w.tolist(),
        "controllability_determinant": lm_mod.controllability_determinant(lm),
        "observability_rank": int(lm_mod.observability_rank(lm)),
        "lyapunov_P_eigenvalues": [float(x) for x in lm_mod.lyapunov_eigenvalues(lm)],
    }


def format_kinematics(d: dict) -> str:
    rows = [
        ("Gamma at nominal", d["gamma_m_per_rad"] * 1e3, "mm/rad"),
        ("installation ratio R", d["installation_ratio"], "-"),
        ("k_eq = k R^2", d["k_eq_N_per_m"], "N/m"),
        ("k_eq, full eq. 3.29", d["k_eq_full_N_per_m"], "N/m"),
        ("c_eq = c R^2", d["c_eq_Ns_per_m"], "N s/m"),
        ("strut free length", d["strut_free_length_m"] * 1e3, "mm"),
        ("lower arm at equilibrium", math.degrees(d["lower_arm_angle_equilibrium_rad"]), "deg"),
        ("  ... with link at minimal state",
         math.degrees(d["lower_arm_angle_equilibrium_link_minimal_rad"]), "deg"),
        ("controllability det", d["controllability_determinant"], ""),
        ("observability rank", d["observability_rank"], ""),
    ]
    out = [f"configuration {d['configuration']}"]
    out += [f"  {name:<34}{val:>14.6g} {unit}" for name, val, unit in rows]
    out.append("  Lyapunov eig(P): " + ", ".join(f"{x:.4g}" for x in
                                                 d["lyapunov_P_eigenvalues"]))
    out.append("  Gamma quartic fit [mm/rad]: " + ", ".join(
        f"{c:.4f}" for c in d["gamma_polynomial_mm_per_rad"]))
    return "\n".join(out)


def _map_data(cfg: Configuration, n_link: int = 91, n_arm: int = 11):
    d = np.linspace(0.0, math.pi, n_link)
    a = np.linspace(cfg.alpha_la_static, cfg.alpha_la_max_defl, n_arm)
    g = np.array([[kin.gamma(cfg, ai, di) for di in d] for ai in a])
    k = np.array([[kin.k_eq_simple(cfg, ai, di) for di in d] for ai in a])
    kf = np.array([[kin.k_eq_full(cfg, ai, di) for di in d] for ai in a])
    c = np.array([[kin.c_eq(cfg, ai, di) for di in d] for ai in a])
    return d, a, g, k, kf, c


def write_maps(cfg: Configuration, out: Path) -> list[Path]:
    """Fig. 3.9-3.14 as CSV (long format) and PNG; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    d, a, g, k, kf, c = _map_data(cfg)
    name = cfg.name.lower()
    files = []
    table = out / f"maps_{name}.csv"
    with table.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["lower_arm_angle_rad", "link_rotation_rad", "gamma_m_per_rad",
                    "k_eq_N_per_m", "k_eq_full_N_per_m", "c_eq_Ns_per_m"])
        for i, ai in enumerate(a):
            for j, dj in enumerate(d):
                w.writerow([f"{ai:.8g}", f"{dj:.8g}", f"{g[i, j]:.8g}", f"{k[i, j]:.8g}",
                            f"{kf[i, j]:.8g}", f"{c[i, j]:.8g}"])
    files.append(table)
    deg = np.degrees(d)
    for key, data, label, fig_no in (
            ("gamma", g * 1e3, "Gamma [mm/rad]", "3.9/3.10"),
            ("k_eq", k, "k_eq = k R^2 [N/m]", "3.11/3.13"),
            ("c_eq", c, "c_eq = c R^2 [N s/m]", "3.12/3.14")):
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
        for i in (0, len(a) // 2, len(a) - 1):
            ax[0].plot(deg, data[i], label=f"alpha_LA = {math.degrees(a[i]):.2f} deg")
        ax[0].axvline(90, color="k", lw=0.6, ls=":")
        ax[0].set_xlabel("link rotation from minimal state [deg]")
        ax[0].set_ylabel(label)
        ax[0].legend(fontsize=8)
        ax[0].grid(alpha=0.3)
        im = ax[1].pcolormesh(deg, np.degrees(a), data, shading="auto")
        fig.colorbar(im, ax=ax[1], label=label)
        ax[1].set_xlabel("link rotation from minimal state [deg]")
        ax[1].set_ylabel("lower-arm angle [deg]")
        fig.suptitle(f"{cfg.name}: {label} (thesis Fig. {fig_no})")
        files.append(_save(plt, fig, out / f"{key}_{name}.png"))
    # Camber and wheel-centre travel over the arm's range.
    arm = np.linspace(cfg.alpha_la_static, cfg.alpha_la_max_defl, 60)
    wc = np.array([kin.wheel_centre(cfg, x) for x in arm])
    th = np.degrees([kin.knuckle_angle(cfg, x) for x in arm])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].plot(np.degrees(arm), th)
    ax[0].set_xlabel("lower-arm angle [deg]")
    ax[0].set_ylabel("knuckle angle Theta [deg]")
    ax[1].plot(wc[:, 0] * 1e3, wc[:, 1] * 1e3)
    ax[1].set_xlabel("wheel centre y [mm]")
    ax[1].set_ylabel("wheel centre z [mm]")
    for x in ax:
        x.grid(alpha=0.3)
    fig.suptitle(f"{cfg.name}: knuckle angle and wheel-centre path, static to max deflection")
    files.append(_save(plt, fig, out / f"wheel_travel_{name}.png"))
    return files


def _save(plt, fig, png: Path) -> Path:
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png
