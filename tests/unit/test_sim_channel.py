"""The lossy channel: statistics within tolerance of the configured values, timing, reproducibility."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.config import ConfigError, config_from_dict
from rmpf_link.config.sim import ChannelConfig
from sim.channel import Channel, Delivery, DeliveryQueue, gilbert_transition_probs, range_loss_probability


def _losses(params: ChannelConfig, n: int, seed: int = 0) -> np.ndarray:
    ch: Channel[int] = Channel(params, seed)
    return np.array([not ch.transmit(float(i), i) for i in range(n)])


def _bursts(lost: np.ndarray) -> list[int]:
    return [len(list(g)) for k, g in itertools.groupby(lost) if k]


def test_no_impairment_by_default():
    ch: Channel[str] = Channel(ChannelConfig(), 0)
    assert ch.transmit(3.5, "x") == [Delivery(3.5, "x")]
    assert ch.counters.as_dict()["lost"] == 0


def test_bernoulli_loss_rate():
    lost = _losses(ChannelConfig(loss_rate=0.2), 20000)
    assert lost.mean() == pytest.approx(0.2, abs=0.015)  # 5 sigma
    assert np.mean(_bursts(lost)) == pytest.approx(1.0 / 0.8, abs=0.05)  # independent losses: geometric bursts


@pytest.mark.parametrize("loss_rate, burst", [(0.2, 5.0), (0.05, 2.0), (0.5, 10.0)])
def test_gilbert_elliott_loss_rate_and_mean_burst(loss_rate, burst):
    n = 100_000
    lost = _losses(ChannelConfig(loss_model="gilbert_elliott", loss_rate=loss_rate, mean_burst_length=burst), n)
    p, r = gilbert_transition_probs(loss_rate, burst)
    lam = 1.0 - p - r  # lag-one correlation of the chain inflates the variance of the mean
    sd_rate = math.sqrt(loss_rate * (1 - loss_rate) / n * (1 + lam) / (1 - lam))
    assert lost.mean() == pytest.approx(loss_rate, abs=5 * sd_rate)
    bursts = _bursts(lost)
    sd_burst = math.sqrt(burst * (burst - 1) / len(bursts))  # geometric sojourn
    assert np.mean(bursts) == pytest.approx(burst, abs=5 * sd_burst + 1e-9)


def test_gilbert_elliott_unreachable_rate_is_a_config_error():
    with pytest.raises(ConfigError) as err:
        config_from_dict({"target_sim": {"channel": {"loss_model": "gilbert_elliott", "loss_rate": 0.6}}}, "c.yaml")
    assert err.value.key == "target_sim.channel.loss_rate"


def test_scheduled_outages_minutes_long():
    params = ChannelConfig(outages_s=((300.0, 180.0), (1000.0, 60.0)))
    ch: Channel[int] = Channel(params, 0)
    lost = {t for t in range(1200) if not ch.transmit(float(t), t)}
    assert lost == set(range(300, 480)) | set(range(1000, 1060))
    assert ch.counters.lost_outage == 240 and ch.counters.lost == 240


def test_delay_with_jitter_distribution():
    params = ChannelConfig(delay_s=0.2, jitter_s=0.1)
    ch: Channel[int] = Channel(params, 3)
    delays = np.array([ch.transmit(float(i), i)[0].deliver_t_s - i for i in range(20000)])
    assert delays.min() >= 0.2
    assert delays.mean() == pytest.approx(0.3, abs=0.005)  # exponential jitter: mean 0.1 ...
    assert delays.std() == pytest.approx(0.1, abs=0.005)  # ... and standard deviation 0.1


def test_reordering_counts():
    params = ChannelConfig(reorder_prob=0.1, reorder_delay_s=2.5)
    ch: Channel[int] = Channel(params, 5)
    q: DeliveryQueue[int] = DeliveryQueue()
    n = 5000
    sent = [ch.transmit(float(i), i) for i in range(n)]
    for d in sent:
        q.push(d)
    held = {i for i, (d,) in enumerate(sent) if d.deliver_t_s > i}
    assert len(held) == ch.counters.held_back == pytest.approx(0.1 * n, abs=5 * math.sqrt(0.09 * n))
    order = [d.payload for d in q.pop_due(math.inf)]
    assert sorted(order) == list(range(n))
    overtaken = {seq for k, seq in enumerate(order) if any(s > seq for s in order[max(0, k - 4) : k])}
    # held back 2.5 s at 1 Hz: overtaken unless the next two were held back as well
    assert overtaken == {i for i in held if i < n - 2 and not {i + 1, i + 2} <= held}


def test_duplicate_counts():
    ch: Channel[int] = Channel(ChannelConfig(duplicate_prob=0.05), 7)
    n = 10000
    deliveries = [d for i in range(n) for d in ch.transmit(float(i), i)]
    assert len(deliveries) == n + ch.counters.duplicated == ch.counters.delivered
    assert ch.counters.duplicated == pytest.approx(0.05 * n, abs=5 * math.sqrt(0.0475 * n))


def test_range_loss_grows_with_distance_from_the_router():
    params = ChannelConfig(router_pos_ned_m=(10.0, 10.0), range_loss_start_m=100.0, range_loss_full_m=400.0)
    assert range_loss_probability(50.0, 100.0, 400.0) == 0.0
    assert range_loss_probability(250.0, 100.0, 400.0) == pytest.approx(0.5)
    assert range_loss_probability(900.0, 100.0, 400.0) == 1.0
    for dist, expected in [(50.0, 0.0), (175.0, 0.25), (250.0, 0.5), (500.0, 1.0)]:
        ch: Channel[int] = Channel(params, 11)
        pos = (10.0 + dist, 10.0, 3.0)
        rate = np.mean([not ch.transmit(float(i), i, pos) for i in range(4000)])
        assert rate == pytest.approx(expected, abs=0.04)
        assert ch.counters.lost_range == ch.counters.lost
    with pytest.raises(ValueError):
        Channel(params, 0).transmit(0.0, 0)  # range loss needs the sender's position


def test_same_seed_same_channel_and_independent_streams():
    params = ChannelConfig(loss_model="gilbert_elliott", loss_rate=0.3, mean_burst_length=3.0, jitter_s=0.5, reorder_prob=0.2, duplicate_prob=0.1)
    runs = []
    for seed in (42, 42, 43):
        ch: Channel[int] = Channel(params, seed)
        runs.append([ch.transmit(float(i), i) for i in range(500)])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]
    # enabling duplicates and jitter leaves the loss pattern of the same seed unchanged
    plain = _losses(ChannelConfig(loss_model="gilbert_elliott", loss_rate=0.3, mean_burst_length=3.0), 500, seed=42)
    assert list(plain) == [not d for d in runs[0]]


def test_delivery_queue_order_and_ties():
    q: DeliveryQueue[str] = DeliveryQueue()
    q.push([Delivery(2.0, "b"), Delivery(1.0, "a"), Delivery(2.0, "c")])
    assert q.next_due_s() == 1.0 and len(q) == 3
    assert q.pop_due(0.5) == []
    assert [d.payload for d in q.pop_due(2.0)] == ["a", "b", "c"]
    assert q.next_due_s() is None


@given(
    loss_rate=st.floats(0.0, 0.9),
    outage=st.tuples(st.floats(0.0, 100.0), st.floats(0.1, 100.0)),
    seed=st.integers(0, 2**32 - 1),
)
@settings(max_examples=40, deadline=None)
def test_counters_always_add_up(loss_rate, outage, seed):
    params = ChannelConfig(loss_rate=loss_rate, outages_s=(outage,), duplicate_prob=0.3, delay_s=0.1, jitter_s=0.2)
    ch: Channel[int] = Channel(params, seed)
    deliveries = [d for i in range(200) for d in ch.transmit(float(i), i)]
    c = ch.counters
    assert c.offered == 200
    assert c.offered - c.lost + c.duplicated == c.delivered == len(deliveries)
    assert all(d.deliver_t_s >= d.payload + 0.1 for d in deliveries)  # never earlier than sent + delay
