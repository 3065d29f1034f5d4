"""rmpf_link: Robust Moving Path Following guidance (Reis, Jain, Aguiar, Sousa).

The pipeline is a row of packages: ``codec`` (wire format, keys, URIs) -> ``estimation``
(target filters, Sec. IV-B) -> ``control`` (the law (8)-(17), actuation) -> ``safety`` (the
engagement state machine) -> ``guidance`` (intake, tick, engine; with ``mavlink``, the sans-IO
autopilot client), on ``model`` (geometry, paths, laws, observers, poses) and ``config``. They
are pure: they read no clock and open no socket. The shell on top (``links``: transports;
``daemon``: the loop, flight log, status; ``cli``: the commands) is where I/O happens; imports
point from the shell to the pipeline, never back (README, "Layout").

Conventions: local NED frame, heading from north positive clockwise seen from
above, SI units and radians, units in names.
"""

__version__ = "0.1.0"
