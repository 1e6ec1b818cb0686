"""The physical-robot stand-in's model, the frame fit and the clock estimate."""

from __future__ import annotations

import math
import random

import pytest

from simulator.frames import fit_clock, fit_transform
from simulator.geometry import Pose
from simulator.standin import StandIn, StandInParams

DT = 0.005


def drive(bot: StandIn, seconds: float, twist=(0.2, 0.0, 0.0), every: float = 0.02) -> None:
    """Command ``twist`` every ``every`` seconds (as a controller would) for ``seconds``."""
    t, last = 0.0, -1.0
    while t < seconds - 1e-9:
        if t - last >= every - 1e-9:
            bot.command(*twist)
            last = t
        bot.step(DT)
        t += DT


def test_it_lags_its_command_and_is_biased_and_noisy_the_same_way_for_a_seed() -> None:
    params = StandInParams(lag_s=0.2, gain=(0.95, 1.0, 1.0), bias=(0.01, 0, 0), noise=(0.002,) * 3)
    a, b = StandIn(params), StandIn(params)
    a.command(0.2, 0.0, 0.0)
    a.step(0.2)  # one time constant in: 63% of the way to its target
    assert a.velocity[0] == pytest.approx((0.95 * 0.2 + 0.01) * (1 - math.exp(-1)), rel=1e-9)
    drive(a, 5.0)
    drive(b, 5.2)
    # It went short of the ideal 1.04 m and not straight (noise), and a seed repeats itself.
    assert 0.95 < a.true_pose.x < 1.05 and a.true_pose.y != 0.0
    c = StandIn(params)
    c.command(0.2, 0.0, 0.0)
    c.step(0.2)
    drive(c, 5.0)
    assert c.true_pose == a.true_pose
    other = StandIn(StandInParams(lag_s=0.2, gain=(0.95, 1, 1), bias=(0.01, 0, 0), seed=7))
    other.command(0.2, 0.0, 0.0)
    other.step(0.2)
    drive(other, 5.0)
    assert other.true_pose != a.true_pose


def test_the_watchdog_stops_it_when_commands_stop_coming() -> None:
    bot = StandIn(StandInParams(lag_s=0.05, watchdog_s=0.25, noise=(0, 0, 0)))
    drive(bot, 1.0)
    assert bot.velocity[0] == pytest.approx(0.2, abs=1e-6)
    x = bot.true_pose.x
    for _ in range(int(0.2 / DT)):  # silence, under the watchdog's time: still going
        bot.step(DT)
    assert bot.stopped_by_watchdog == 0 and bot.velocity[0] > 0.19
    for _ in range(int(1.0 / DT)):
        bot.step(DT)
    assert bot.stopped_by_watchdog == 1
    assert abs(bot.velocity[0]) < 1e-6
    # It coasted to a stop (the lag), a few centimetres past where the watchdog fired.
    assert x + 0.048 < bot.true_pose.x < x + 0.048 + 0.02


def test_it_reports_in_its_own_frame_and_on_its_own_clock() -> None:
    frame = Pose(10.0, -2.0, math.radians(30))
    bot = StandIn(
        StandInParams(
            start=Pose(12.0, 1.0, math.radians(45)),
            frame=frame,
            clock_offset_s=100.0,
            clock_drift=2e-4,
            noise=(0, 0, 0),
        )
    )
    odom = bot.odometry()
    assert frame.compose(odom).distance(bot.true_pose) < 1e-12
    assert odom.theta == pytest.approx(math.radians(15))
    bot.step(10.0)
    assert bot.clock() == pytest.approx(100.0 + 10.0 * (1 + 2e-4))


def test_the_frame_fit_recovers_a_known_transform() -> None:
    truth = Pose(3.2, -1.7, math.radians(23.0))
    rng = random.Random(3)
    real = [Pose(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3)) for _ in range(5)]
    noise = 0.0003  # m: what a pose stream's jitter leaves
    sim = [
        Pose(p.x + rng.gauss(0, noise), p.y + rng.gauss(0, noise), p.theta)
        for p in (truth.compose(r) for r in real)
    ]
    fit = fit_transform(sim, real)
    assert fit.points == 5
    assert math.hypot(fit.transform.x - truth.x, fit.transform.y - truth.y) < 0.001
    assert abs(math.degrees(fit.transform.theta - truth.theta)) < 0.05
    # The headings agree but for the fitted rotation's own error.
    assert 0 < fit.residual_m < 0.001 and fit.residual_rad < math.radians(0.05)
    # Exactly three points, no noise: exact.
    exact = fit_transform([truth.compose(r) for r in real[:3]], real[:3])
    assert exact.transform.distance(truth) < 1e-9 and exact.residual_m < 1e-9
    with pytest.raises(ValueError, match="at least 3"):
        fit_transform(sim[:2], real[:2])
    with pytest.raises(ValueError, match="one place"):
        fit_transform(sim[:3], [real[0]] * 3)


def test_the_clock_estimate_recovers_a_known_offset_and_drift() -> None:
    offset, drift = 1234.5, 150e-6  # the robot's clock: 1234.5 s ahead, 150 ppm fast
    rng = random.Random(11)
    samples = []
    for i in range(40):
        sent = 2.0 + i * 0.5
        up, down = rng.uniform(0.0002, 0.002), rng.uniform(0.0002, 0.002)  # asymmetric paths
        remote = offset + (1 + drift) * (sent + up)
        samples.append((sent, remote, sent + up + down))
    fit = fit_clock(samples)
    assert fit.offset == pytest.approx(offset, abs=0.002)
    assert fit.rate - 1 == pytest.approx(drift, abs=20e-6)
    assert 0 < fit.offset_sd < 0.002 and 0 < fit.rate_sd < 50e-6
    # Mapping a robot timestamp back to the bus clock.
    assert fit.to_local(offset + (1 + drift) * 10.0) == pytest.approx(10.0, abs=0.002)
    with pytest.raises(ValueError, match="at least 2"):
        fit_clock(samples[:1])
    with pytest.raises(ValueError, match="before it was sent"):
        fit_clock([(1.0, 0.0, 0.5), (2.0, 1.0, 2.1)])


def test_a_differential_stand_in_moves_along_its_heading_and_drops_the_sideways_part(
    caplog,
) -> None:
    omni = StandIn(StandInParams(start=Pose(0, 0, math.pi / 2), noise=(0, 0, 0)))
    diff = StandIn(StandInParams(start=Pose(0, 0, math.pi / 2), noise=(0, 0, 0), differential=True))
    for bot in (omni, diff):
        drive(bot, 1.0, twist=(0.2, 0.1, 0.0))  # forward (+y here) and sideways (-x)
    assert omni.true_pose.x < -0.05 and omni.lateral_dropped == 0
    assert diff.true_pose.x == pytest.approx(0.0, abs=1e-12)  # never sideways
    assert 0.15 < diff.true_pose.y < 0.2 and diff.lateral_dropped == 50
    assert diff.velocity[1] == 0.0
    said = [r for r in caplog.records if "drops the sideways part" in r.getMessage()]
    assert len(said) == 1  # said once, not 50 times
