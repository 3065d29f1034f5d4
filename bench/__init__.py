"""Benchmarks of rmpf_link (issue 6): ``python -m bench [--quick] [--json FILE]``.

One module per figure family, each a ``run(quick: bool) -> Figures`` returning top-level
numbers and detail: :mod:`bench.micro` (control step, estimator, pymavlink and numpy
baselines), :mod:`bench.zenoh_rtt` (two-process ping-pong baseline), :mod:`bench.daemon`
(CPU, RSS, loop jitter of ``rmpf-link run``; end-to-end latency through an instrumented
``GuidanceLoop``), :mod:`bench.simspeed` (lockstep real-time factor, 100-run Monte Carlo),
:mod:`bench.fleet` (20 daemons through a Zenoh router, alone and as one team). Standalone, not
in the default run: :mod:`bench.team_slots` (a team member's CPU per message heard, by arrival
pattern). Processes talk on loopback only,
on ports picked at run time. Nothing here is imported by the package or the tests' logic.
"""
