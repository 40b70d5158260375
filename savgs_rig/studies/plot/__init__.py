"""``savgs-rig plot``: PNG figures of a sweep's table or of a run's recording.

Owns the figures drawn from finished outputs (matplotlib, headless: figures are
``matplotlib.figure.Figure`` objects rendered by the Agg canvas, never pyplot):

``table``      a sweep's ``results.csv`` + ``sweep.json`` read back; the metric columns,
               the passive level and the constraints' allowed maxima of either row kind
               (a run's summary or ``method: exact``)
``sweep``      curves (1 axis, or a numeric axis with categorical series; ``bandwidth.png``
               over ``controller.cutoff_hz``), carpets (2 axes; small multiples of them
               for 3 or 4 axes) and constraint plots with
               the allowed maxima dashed; a sweep file's ``band`` axes drawn as a band
               (minimum to maximum) around the nominal curve (``sensitivity.png``)
``history``    time histories of a ``run`` or ``compare`` folder from its recording
``command``    which figures an input folder gives, PNG bytes, the atomic write

May import: ``results``, ``studies.sweep.table`` and everything below them.
"""
