"""The guidance daemon: engagement state machine, target intake, guidance tick, loop and CLI."""
