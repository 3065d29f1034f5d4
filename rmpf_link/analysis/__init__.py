"""analysis: reading runs after the fact: flight-log figures and scoring against ground truth.

``series`` (a flight log as arrays over time, the truth file), ``plotting`` (the paper's
figures from a flight log, drawn for ``rmpf-link plot``; docs/flight-log.md) and ``scoring``
(the true MPF error of a run from the simulators' ground truth and the daemon's gamma).
Offline only: nothing here runs in the control loop. It may import :mod:`rmpf_link.model`, the
flight-log reader of :mod:`rmpf_link.daemon`, numpy and matplotlib; nothing imports it but the
CLI and the simulators.
"""
