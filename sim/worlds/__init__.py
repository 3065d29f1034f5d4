"""Lockstep worlds: the paper's scenario, the whole system in one process, a team, the in-memory IMC link."""
