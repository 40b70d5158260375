"""The energy-equivalent linear quarter car and its inputs.

Owns: ``plant`` (eq. 3.45-3.46 and its checks), ``savgs_filter`` (the SAVGS low
pass), ``closed_loops``, ``loop_statistics`` (exact white-noise statistics),
``sampled_loops`` (sampled statistics, LTI simulation), ``lti`` (the one exact
discretisation), ``linear_model`` (their public names re-exported), ``roads`` (cam
bump, white-noise highway, sine; the cam's exact profile).
May import: ``vehicle`` and the modules below it.
"""
