"""The hardware that moves the link: actuators and the load they see.

Owns: ``actuators`` (MG996R servo, DC motor with its speed loop; their limits),
``link_load`` (link torque eq. 3.3, power, limit verdicts).
May import: ``model``, ``vehicle`` and below.
"""
