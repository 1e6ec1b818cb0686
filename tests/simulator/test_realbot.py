"""The physical-robot stand-in as a process on the bus: twists in, odometry out, in its own
frame and on its own clock, with a heartbeat and a command watchdog."""

from __future__ import annotations

import math
import time

import pytest

import ipc
from simulator import messages as M
from simulator.frames import fit_clock
from tests.conftest import wait_until


def start_realbot(procs, address: str, *args: str):
    proc = procs.start(
        "-m", "simulator.realbot", "--name", "realbot-1", "--central", address, *args
    )
    line = proc.stdout.readline()
    assert "realbot-1 up" in line, (line, proc.stderr.read())
    return proc


@pytest.mark.timeout(60)
def test_a_twist_in_odometry_out_in_its_own_frame_and_clock(procs, central_proc) -> None:
    start_realbot(
        procs,
        central_proc,
        "--start",
        "12,1,90",
        "--frame",
        "10,0,90",
        "--clock-offset",
        "500",
        "--clock-drift",
        "200",
        "--lag",
        "0.1",
        "--noise",
        "0,0,0",
        "--rate",
        "40",
        "--delay",
        "0.01",
    )
    bus = ipc.Module("tester", central_proc)
    odoms: list[tuple[float, M.RealOdometry]] = []
    beats: list[M.RealHeartbeat] = []
    bus.subscribe(M.RealOdometry, lambda m, env: odoms.append((time.time(), m)))
    bus.subscribe(M.RealHeartbeat, lambda m, env: beats.append(m))
    try:
        assert wait_until(lambda: len(odoms) > 5, 5.0, lambda: bus.listen(0.02))
        first = odoms[-1][1]
        # It starts at (12, 1) facing +y in the station; its frame's origin is (10, 0)
        # facing +y: so it reports (1, -2) facing 0.
        assert (first.x, first.y, first.theta) == pytest.approx((1.0, -2.0, 0.0), abs=1e-9)
        # Drive forward (body x) for 1 s at 0.2 m/s, commands at 50 Hz, as a controller does.
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            bus.publish(M.RealTwist("realbot-1", 0.2, 0.0, 0.0), to="realbot-1")
            bus.listen(0.02)
        truth = bus.query(M.TruthQuery(), to="realbot-1")
        # It moved +y in the station (its heading), short of 0.2 m by the lag's 0.1 s.
        assert 0.14 < truth.y - 1.0 < 0.2 and abs(truth.x - 12.0) < 1e-6
        assert truth.commands >= 40
        # The stamps are its own clock's: 500 s ahead.
        assert odoms[-1][1].stamp > 500.0
        # Then silence: the watchdog stops it and the heartbeat says so.
        assert wait_until(
            lambda: bool(beats) and beats[-1].status == "watchdog", 3.0, lambda: bus.listen(0.02)
        )
        wait_until(lambda: False, 1.0, lambda: bus.listen(0.02))  # it coasts (the lag)
        stopped = bus.query(M.TruthQuery(), to="realbot-1")
        assert stopped.watchdog_stops == 1
        wait_until(lambda: False, 0.3, lambda: bus.listen(0.02))
        still = bus.query(M.TruthQuery(), to="realbot-1")
        assert math.hypot(still.x - stopped.x, still.y - stopped.y) < 1e-4
        # Exchanged timestamps give its clock's rate (200 ppm fast) and offset.
        samples = []
        for _ in range(30):
            sent = time.time()
            reply = bus.query(M.TimeProbe(sent), to="realbot-1")
            samples.append((sent, reply.remote, time.time()))
            bus.listen(0.01)
        fit = fit_clock(samples)
        # Over a third of a second of probes, the rate is known to a few hundred ppm only,
        # but the mapping of a fresh stamp is good to the round trip.
        recent = odoms[-1]
        assert abs(fit.to_local(recent[1].stamp) - (recent[0] - 0.01)) < 0.05
        assert fit.offset_sd < 0.01
    finally:
        bus.close()
