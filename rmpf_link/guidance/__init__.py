"""guidance: the daemon's logic between its links, assembled from the pipeline; no I/O.

``intake`` (every target sample validated before it reaches the estimator), ``tick`` (one
guidance tick: intake -> estimator -> state machine -> law -> envelope -> ramp, :class:`Guidance`),
``record`` (the flight-log record of a tick) and ``engine`` (:class:`DaemonEngine`: MAVLink
messages and target payloads in, messages and flight-log records out). Times on the daemon's
monotonic clock are arguments: the loop and the lockstep world drive the same code. It may
import every stage of the pipeline (:mod:`~rmpf_link.codec`, :mod:`~rmpf_link.estimation`,
:mod:`~rmpf_link.control`, :mod:`~rmpf_link.safety`), :mod:`rmpf_link.mavlink` for the
autopilot, :mod:`rmpf_link.model` and :mod:`rmpf_link.config`; never the shell (links, daemon,
cli), a socket, a thread or a clock.
"""
