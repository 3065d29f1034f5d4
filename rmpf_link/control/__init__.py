"""control: one control tick of robust MPF, from a vehicle pose and a target estimate to a command.

``params`` (the law's explicit parameters, :class:`~rmpf_link.control.params.LawParams`),
``step`` (the reference tick :func:`~rmpf_link.control.step.mpf_step` and ``MPFController``),
``planar`` (the scalar planar kernel, equal to ``mpf_step`` to 1e-12), ``factory``
(``make_controller``), ``protocol`` (the ``Controller`` the guidance tick needs), ``feasibility``
(Remark III.3), and what a real vehicle can act on: ``actuation`` (turn authority, rudder rules)
and ``steering`` (the steering class from what the autopilot reports). Pure: time steps are
arguments. It may import :mod:`rmpf_link.model`, :mod:`rmpf_link.config` (to build its
parameters), numpy and the standard library; never a clock, socket, thread or MAVLink library.
"""
