"""mavlink: MAVLink 2 without sockets: the autopilot client, setpoints, message signing, target messages.

``autopilot_client`` (the companion side of the autopilot link: message objects in, message
objects out; modes, arming, telemetry), ``setpoints`` (the setpoint per dialect: frame,
type_mask, position, velocity; PX4's position reference), ``signing`` (the one MAVLink 2
signature check of every MAVLink link, its epoch and timestamps) and ``target_messages``
(FOLLOW_TARGET / GLOBAL_POSITION_INT to target samples and back). Sans-IO: times are arguments,
nothing here opens a port. With :mod:`rmpf_link.links` it is the only room that imports
pymavlink; besides that it may import :mod:`rmpf_link.model`, :mod:`rmpf_link.codec`,
:mod:`rmpf_link.config` and the standard library, never the shell (links, daemon, cli).
"""
