"""Studies built from runs: passive against active, sweeps, weight searches.

Owns: ``compare`` (the verdict run), ``sweep`` (weights, bandwidth, geometry),
``tuning`` (weight searches), ``bound`` (the offline optimum, ``savgs-rig bound``).
May import: ``runner``, ``scenario`` and everything below them.
"""
