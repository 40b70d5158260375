"""Adapter from a scenario to the MuJoCo rig (``savgs_rig.multibody``)."""

from __future__ import annotations

from .trace import Trace


def simulate_multibody_scenario(setup) -> Trace:
    """Run the scenario on the multibody rig; returns a Trace."""
    from . import multibody

    scn = setup.scenario
    controller = None
    if not setup.passive:
        from .rig_control import RigController

        controller = RigController(setup)
    trace = multibody.simulate_multibody(
        setup.cfg, setup.road, duration=scn.duration_s, timestep=scn.timestep_s,
        exciter=scn.road.exciter, controller=controller)
    if controller is not None:
        controller.finish(trace)
    return trace
