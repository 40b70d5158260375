"""The passive-vs-active verdict: every constraint, one check each.

An active design passes when, against the passive run on the same road and start
(SPEC section 5: road holding and constraints judged against passive, so that the
verdict never hinges on a flag the passive rig already breaks):

- ``body_acc``: its body-acceleration rms improves by at least the required percent;
- ``tyre_defl``: its tyre-deflection rms is not larger than passive's;
- ``tyre_liftoff``: its tyre is lifted off no longer than passive's;
- ``strut_stop``, ``arm_stop``: it touches no end stop (strut stroke, lower-arm
  travel) that passive did not touch; where passive touched one, it stays there no
  longer (a model that cannot tell end stops fails these checks: no verdict without
  the data);
- ``rattle_space``: body-to-wheel travel rms <= y2_max / 3 (the 99.7 % rule) and its
  peak <= y2_max; if passive breaks the rule too, active must not be worse (rms and
  peak not larger);
- ``link_range``: the link never sat on an end of its range (the drive clamps it
  there, so the time at the block's range stop is what can fail);
  ``link_speed``, ``link_torque``: the link stayed inside its actuator's speed and
  torque limits (``link_load.link_stats``).

Each check is a :class:`summary.Check`; the verdict is the conjunction.
"""

from __future__ import annotations

from savgs_rig.results.summary import Check

# Relative slack for "not worse than passive": two runs on the same road and start
# are deterministic, so only rounding separates equal values.
_REL = 1e-9


def _not_worse(active: float, passive: float) -> bool:
    return active <= passive * (1.0 + _REL) + 1e-15


def checks(passive: dict, active: dict, improvement_pct: dict,
           min_improvement: float) -> list[Check]:
    """All verdict checks of ``active`` against ``passive`` (summary dicts)."""
    pc, ac = passive["constraints"], active["constraints"]
    pr, ar = passive["rms"], active["rms"]
    out = []
    imp = improvement_pct["body_acc"]
    out.append(Check("body_acc", pr["body_acc"], ar["body_acc"],
                     pr["body_acc"] * (1.0 - min_improvement / 100.0), "m/s^2",
                     f"rms improvement over passive >= {min_improvement:g} %",
                     imp is not None and imp >= min_improvement))
    out.append(Check("tyre_defl", pr["tyre_defl"], ar["tyre_defl"], pr["tyre_defl"], "m",
                     "rms not larger than passive's",
                     _not_worse(ar["tyre_defl"], pr["tyre_defl"])))
    out.append(Check("tyre_liftoff", pc["tyre_liftoff_s"], ac["tyre_liftoff_s"],
                     pc["tyre_liftoff_s"], "s", "lifted off no longer than passive",
                     _not_worse(ac["tyre_liftoff_s"], pc["tyre_liftoff_s"])))
    for stop, what in (("strut", "strut stroke"), ("arm", "lower-arm travel")):
        p, a = pc[f"{stop}_stop_s"], ac[f"{stop}_stop_s"]
        known = p is not None and a is not None
        out.append(Check(f"{stop}_stop", p, a, p, "s",
                         f"no end stop of the {what} that passive did not touch"
                         + ("" if known else " (the model does not report it)"),
                         known and (a == 0.0 or (p > 0.0 and _not_worse(a, p)))))
    y2 = ac["susp_defl_max_m"]
    a_ok, p_ok = ac["rattle_space_ok"], pc["rattle_space_ok"]
    if p_ok:
        rattle = a_ok
        rule = "susp_defl rms <= y2_max/3 and peak <= y2_max"
    else:
        rattle = a_ok or (_not_worse(ar["susp_defl"], pr["susp_defl"])
                          and _not_worse(ac["susp_defl_peak_m"], pc["susp_defl_peak_m"]))
        rule = ("susp_defl rms <= y2_max/3 and peak <= y2_max, or (passive breaks it) "
                "rms and peak not larger than passive's")
    out.append(Check("rattle_space", pr["susp_defl"], ar["susp_defl"], y2 / 3.0, "m", rule,
                     bool(rattle)))
    link = active.get("link") or {}
    broken = set(link.get("limits_broken", ["no link data"]))
    lim = link.get("limits") or {}
    rng = lim.get("range_rad")
    # The SAVGS block clamps the commanded angle to the range and stops the link at its
    # ends, so "inside the range" alone cannot fail: the check is the time the block
    # spent at either (a design inside its range by construction spends none).
    times = [link.get("time_at_range_clamp_s"), link.get("time_at_link_stop_s")]
    at_stop = None if None in times else max(times)
    values = {"range": (at_stop, 0.0, "s",
                        "link never at an end of its range "
                        f"({_deg_range(rng)}; time at the block's range clamp or stop)"),
              "speed": (link.get("speed_peak_rad_per_s"), lim.get("max_speed_rad_per_s"),
                        "rad/s", "link speed peak within the actuator's no-load speed"),
              "torque": (link.get("torque_peak_N_m"), lim.get("max_torque_N_m"), "N m",
                         "link torque peak within the actuator's stall torque")}
    for key, (value, limit, unit, rule) in values.items():
        ok = bool(link) and key not in broken and "non-finite" not in broken
        if key == "range":
            ok = ok and at_stop is not None and at_stop == 0.0
        out.append(Check(f"link_{key}", None, value, limit, unit, rule, ok))
    return out


def _deg_range(rng) -> str:
    import math

    return "range unknown" if not rng else \
        f"{math.degrees(rng[0]):.0f}-{math.degrees(rng[1]):.0f} deg"


def failure_reasons(results: list[Check]) -> list[str]:
    """One phrase per failed check."""
    return [f"{c.name}: {c.rule} (passive {_fmt(c.passive)}, active {_fmt(c.active)} "
            f"{c.unit})" for c in results if not c.passed]


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.4g}"
