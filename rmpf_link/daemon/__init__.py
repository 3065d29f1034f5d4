"""daemon: the guidance daemon's process shell: the loop, its clock, the flight log, status, signals.

``loop`` (the real-time loop: sleeps to each deadline, drains the autopilot link, runs the
engine's tick, sends what it returns), ``clock``, ``flightlog`` (``flight.jsonl`` and
``telemetry.tlog``), ``status`` (``status.json``, read by ``rmpf-link health``) and ``stop_signals``
(SIGINT/SIGTERM without a lock in a handler). This is where time, threads and files are; the
logic it drives is :mod:`rmpf_link.guidance`. It may import the pipeline, :mod:`rmpf_link.links`
for the transports and the standard library; nothing in the pipeline (model, codec, config,
estimation, control, safety, mavlink, guidance) imports it.
"""
