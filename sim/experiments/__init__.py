"""``rmpf-sim experiment``: the lockstep experiments, one module each (the command: :mod:`sim.experiments.command.command`)."""
