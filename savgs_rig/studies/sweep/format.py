"""The printed account of a sweep (the table ``savgs-rig sweep`` shows)."""

from __future__ import annotations

import math

from savgs_rig.studies.sweep.tables import MODEL_NOTE


def _pct(v) -> str:
    return "    -" if v is None else f"{v:+6.1f}"


def _num(v, fmt=".3g") -> str:
    return "-" if v is None else format(v, fmt)


def format_result(res: dict) -> str:
    """A short human-readable account of a sweep."""
    s = res["scenario"]
    lim = res["limits"]["max_link_speed_rad_per_s"]
    lines = [f"{res['kind']} sweep of {s['name']} ({s['configuration']}), road "
             f"{res['road']['type']}, design {res['design']}, linear model; link limit "
             f"{lim:.2f} rad/s (MG996R); {res['wall_s']:.2f} s",
             f"  note: {res.get('model_note', MODEL_NOTE)}"]
    if res["kind"] == "weights":
        g, c = res["grid"], res["counts"]
        lines.append(f"  {g['x_axis']} x {g['y_axis']} = {len(g['x_values'])} x "
                     f"{len(g['y_values'])} at {g['fixed']} = {g['fixed_value']:g}: "
                     f"{c['stable']} stable, {c['over_speed']} over speed, "
                     f"{c['feasible']} feasible")
        for label, p in (("best feasible", res["best_feasible"]),
                         ("best stable", res["best_stable"]),
                         ("scenario design", res["scenario_design"])):
            if p is None:
                lines.append(f"  {label:<16} none")
                continue
            lines.append(f"  {label:<16} r = ({p['r1']:.3g}, {p['r2']:.3g}, {p['r3']:.3g}): "
                         f"PC body {_pct(p['pc_body_acc'])} %, tyre "
                         f"{_pct(p['pc_tyre_defl'])} %, travel {_pct(p['pc_susp_defl'])} %, "
                         f"link peak {_num(p['link_speed_peak'])} rad/s")
    elif res["kind"] == "bandwidth":
        lines.append(f"  {'f_c [Hz]':>9} {'PC body':>8} {'PC tyre':>8} {'PC trav':>8} "
                     f"{'link pk':>8} {'slowest':>9}  stable feasible")
        for p in res["points"]:
            lines.append(f"  {p['cutoff_hz']:>9.3g} {_pct(p.get('pc_body_acc')):>8} "
                         f"{_pct(p.get('pc_tyre_defl')):>8} {_pct(p.get('pc_susp_defl')):>8} "
                         f"{_num(p.get('link_speed_peak')):>8} "
                         f"{_num(p.get('slowest_pole')):>9}  {str(p['stable']):<6} "
                         f"{p['feasible']}")
        if res.get("ideal"):
            lines.append(f"  no filter (ideal loop): PC body {_pct(res['ideal']['pc_body_acc'])}"
                         f" %, tyre {_pct(res['ideal']['pc_tyre_defl'])} %")
    else:
        unit = res["field_unit"]
        sc, u = (1e3, "mm") if unit == "m" else (180 / math.pi, "deg")
        lines.append(f"  {res['field']} [{u}] (table {res['table_value'] * sc:.4g}); scenario "
                     f"weights {tuple(res['weights'])}; best feasible of a carpet")
        lines.append(f"  {'value':>8} {'Gamma':>7} {'|R|':>6} {'k_eq':>6} {'PC body':>8} "
                     f"{'PC tyre':>8} {'link pk':>8} | {'best ok':>7} {'its link':>8}")
        for p in res["points"]:
            if p.get("error"):
                lines.append(f"  {p['value'] * sc:>8.4g}  {p['error']}")
                continue
            lines.append(
                f"  {p['value'] * sc:>8.4g} {p['gamma'] * 1e3:>7.3f} "
                f"{abs(p['installation_ratio']):>6.4f} {p['k_eq']:>6.1f} "
                f"{_pct(p.get('pc_body_acc')):>8} {_pct(p.get('pc_tyre_defl')):>8} "
                f"{_num(p.get('link_speed_peak')):>8} | "
                f"{_pct(p.get('best_feasible_pc_body_acc')):>7} "
                f"{_num(p.get('best_feasible_link_speed_peak')):>8}")
        lines.append("  (Gamma in mm/rad, k_eq in N/m, link speed peaks in rad/s; PC in % vs "
                     "the passive rig of the same geometry)")
    return "\n".join(lines)
