"""Adapter from a scenario to the MuJoCo rig (``savgs_rig.sim.rig.loop``)."""

from __future__ import annotations

from savgs_rig.sim.trace import Trace


def simulate_multibody_scenario(setup) -> Trace:
    """Run the scenario on the multibody rig; returns a Trace."""
    from savgs_rig.sim.rig import loop as multibody

    scn = setup.scenario
    controller = None
    if not setup.passive:
        from savgs_rig.sim.rig.control import RigController

        controller = RigController(setup)
    trace = multibody.simulate_multibody(
        setup.cfg, setup.road, duration=scn.duration_s, timestep=scn.timestep_s,
        exciter=scn.road.exciter, controller=controller)
    if controller is not None:
        controller.finish(trace)
    return trace
