"""savgs-rig: a virtual test rig for a quarter car with a Series Active Variable
Geometry Suspension (SAVGS), reproducing and extending a thesis's Simscape study
in MuJoCo.

The package is a one-way pipeline (docs/architecture.md; tests/test_architecture.py
fails on an import against it): ``errors``/``paths`` -> ``vehicle`` -> ``model`` ->
``hardware`` -> ``control`` -> ``sim`` -> ``results`` -> ``scenario`` -> ``runner`` ->
``studies`` -> ``bench`` -> ``cli``.
"""

__version__ = "0.1.0"
