"""The engagement state machine (rmpf_link/safety/states.py): how a coasting target shows, and the states around it."""

from __future__ import annotations

from dataclasses import replace

import pytest

from rmpf_link.safety.states import STREAMING_STATES, Inputs, State, next_state

FLYING = Inputs(
    heartbeat_fresh=True, armed=True, guided=True, pose_fresh=True, target_status="tracking",
    target_lost_for_s=0.0, hold_timeout_s=60.0, envelope_violation=None,
)  # fmt: skip


def test_a_coasting_target_is_not_lost_and_streams():
    coasting = replace(FLYING, target_status="coasting", target_age_s=10.1, target_coasted_s=0.1, target_pos_std_m=0.14)
    state, reason = next_state(State.ENGAGED, coasting)
    assert state is State.COASTING and state in STREAMING_STATES
    assert reason == "no target fix for 10 s: following its prediction (position std 0.1 m)"
    assert next_state(State.COASTING, replace(coasting, target_coasted_s=20.0))[0] is State.COASTING
    assert next_state(State.COASTING, FLYING) == (State.ENGAGED, "target re-acquired")


def test_the_hold_after_a_coast_says_how_long_and_how_uncertain():
    lost = replace(FLYING, target_status="lost", target_coasted_s=50.0, target_pos_std_m=2.61)
    assert next_state(State.COASTING, lost) == (
        State.TARGET_LOST, "coasted 50 s (position std 2.6 m): holding the target at its last received pose",
    )  # fmt: skip
    # no coast (coast_s 0, or the prediction already beyond the bound at the timeout): the paper's fallback
    no_coast = replace(lost, target_coasted_s=0.0)
    assert next_state(State.ENGAGED, no_coast) == (State.TARGET_LOST, "target timed out: holding it at its last received pose")
    held = replace(lost, target_lost_for_s=60.0)
    assert next_state(State.TARGET_LOST, held)[0] is State.HOLDING


@pytest.mark.parametrize(
    "change, state",
    [
        ({"guided": False}, State.STANDBY),  # a pilot's take-over wins over a coast
        ({"heartbeat_fresh": False}, State.DISCONNECTED),
        ({"envelope_violation": "range from target 612 m > 500 m"}, State.HOLDING),
        ({"pose_fresh": False}, State.STANDBY),
    ],
)
def test_what_outranks_coasting(change, state):
    x = replace(FLYING, target_status="coasting", target_age_s=12.0, **change)
    assert next_state(State.COASTING, x)[0] is state
