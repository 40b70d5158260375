"""Studies built from runs: passive against active, sweeps, weight searches.

Owns: ``compare`` (the verdict run), ``sweep`` (weights, bandwidth, geometry),
``tuning`` (weight searches).
May import: ``runner``, ``scenario`` and everything below them.
"""
