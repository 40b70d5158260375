"""Studies built from runs: passive against active, sweeps, weight searches.

Owns: ``compare`` (the verdict run), ``sweep`` (weights, bandwidth, geometry),
``tuning`` (weight searches), ``bound`` (the offline optimum, ``savgs-rig bound``),
``plot`` (PNGs of a sweep's table or a run's recording, ``savgs-rig plot``),
``pareto`` (comfort against the link's speed limit, ``savgs-rig pareto``).
May import: ``runner``, ``scenario`` and everything below them.
"""
