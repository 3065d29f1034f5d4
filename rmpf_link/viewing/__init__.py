"""viewing: the follow in Foxglove: MCAP flight logs, a live WebSocket view and replay (docs/viewing.md).

Two tiers. Pure (no I/O, no clock, no SDK; checked as core by tests/unit/test_core_purity.py):
``frames`` (frame ids, NED/ENU rotations, quaternions, covariances) and ``messages`` (a tick's
flight-log record -> the messages of every topic, as plain data). I/O: ``sink`` (the
``foxglove-sdk`` context: channels, the MCAP writer, the WebSocket server), ``recording``
(file names, reading an MCAP back), ``tlog`` (the EKF origin of an older log), ``replay`` and
``layout`` (docs/foxglove-layout.json, built with ``foxglove.layouts``).
This ``__init__`` imports nothing, so importing the pure tier loads no I/O module.
"""
