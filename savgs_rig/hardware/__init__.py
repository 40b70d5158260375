"""The hardware that moves the link: actuators and the load they see.

Owns: ``dc_motor`` (the thesis's DC motor with its speed loop), ``servo`` (the
reduced MG996R, ``controller.actuator: servo_ideal``), ``hobby_servo`` (the MG996R
as it is driven: 50 Hz position frames, deadband, backlash, gear friction, rotor
inertia; opt-in, ``controller.actuator: mg996r``), ``actuator_figures`` (what an
actuator did over a run: tracking error, deadband, backlash, supply limit),
``actuator_common`` (limits, end stops, the step call),
``actuators`` (both named in one place, the step benchmark), ``link_load`` (link
torque eq. 3.3, power, limit verdicts).
May import: ``model``, ``vehicle`` and below.
"""
