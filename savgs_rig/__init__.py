"""savgs-rig: a virtual test rig for a quarter car with a Series Active Variable
Geometry Suspension (SAVGS), reproducing and extending a thesis's Simscape study
in MuJoCo."""

__version__ = "0.1.0"
