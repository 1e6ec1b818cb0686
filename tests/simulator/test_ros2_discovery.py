"""Discovery of a ROS 2 node as it runs with Cyclone DDS's own defaults (multicast on the
interface Cyclone picks, no participant index), in network namespaces the test makes, so
that no multicast leaves this machine's own namespace (tests/netns.py).

The peer (tests/simulator/dds_peer.py) has no configuration of ours. Our default, unicast
on loopback, does not find it (measured: no odometry in 10 s); ``--interface auto`` (one
host) and ``--interface ADDR`` (a LAN) do."""

from __future__ import annotations

import random

import pytest

import ipc
from simulator import messages as M
from tests import netns
from tests.conftest import wait_until

pytestmark = pytest.mark.skipif(bool(netns.available()), reason=netns.available() or "")


def _found(procs, central: str, peer_ns: str, bridge_ns: str, interface: str) -> None:
    """The peer in ``peer_ns``, the bridge in ``bridge_ns`` on ``interface``: the peer's
    odometry comes onto the bus, and our twists reach the peer."""
    domain = str(random.randint(100, 200))
    peer = procs.start(
        "-m", "tests.simulator.dds_peer", "--domain", domain, "--x", "1.5", "--y", "-2.5",
        prefix=("ip", "netns", "exec", peer_ns),
    )  # fmt: skip
    assert peer.stdout.readline().startswith("dds_peer: up"), peer.stderr.read()
    br = procs.start(
        "-m", "simulator.ros2", "--robot", "realbot-1", "--domain", domain,
        "--central", central, "--interface", interface,
        prefix=("ip", "netns", "exec", bridge_ns),
    )  # fmt: skip
    assert "bridging realbot-1" in br.stdout.readline(), br.stderr.read()
    bus = ipc.Module("tester", central)
    odoms: list[M.RealOdometry] = []
    bus.subscribe(M.RealOdometry, lambda m, env: odoms.append(m))
    try:
        # Discovered within 8 s of both being up (the measure; it takes ~0.1 s).
        assert wait_until(lambda: odoms, 8.0, lambda: bus.listen(0.02)), "peer not discovered"
        assert (odoms[-1].robot, odoms[-1].x, odoms[-1].y) == ("realbot-1", 1.5, -2.5)
        for _ in range(25):  # a second of commands: the peer prints what it reads
            bus.publish(M.RealTwist("realbot-1", 0.2, 0.0, -0.1), to="realbot-1")
            bus.listen(0.04)
    finally:
        bus.close()
        peer.terminate()
        out, _ = peer.communicate(timeout=10)
    twists = [line for line in out.splitlines() if line.startswith("twist ")]
    assert twists and twists[-1] == "twist 0.2 0.0 -0.1", out[-300:]


@pytest.mark.timeout(60)
def test_a_peer_on_cyclones_defaults_is_found_on_one_host_with_interface_auto(
    procs, central_proc
) -> None:
    with netns.hosts(["host", "other"]) as hosts:  # "other" only gives the host a network
        ns = hosts["host"][0]
        _found(procs, central_proc, ns, ns, "auto")


@pytest.mark.timeout(60)
def test_a_peer_on_cyclones_defaults_on_another_host_is_found_through_interface(
    procs, central_proc
) -> None:
    with netns.hosts(["here", "there"]) as hosts:
        (here, address), (there, _) = hosts["here"], hosts["there"]
        _found(procs, central_proc, there, here, address)
