"""rmpf_link: Robust Moving Path Following guidance (Reis, Jain, Aguiar, Sousa).

The core (``geometry``, ``paths``, ``laws``, ``observers``, ``feasibility``,
``estimation``, ``codec``, ``config``) is pure: it reads no clock and imports no
network library. Only ``links``, the daemon loop and the CLIs touch I/O.

Conventions: local NED frame, heading from north positive clockwise seen from
above, SI units and radians, units in names.
"""

__version__ = "0.1.0"
