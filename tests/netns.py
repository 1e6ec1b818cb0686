"""Hosts for tests: network namespaces joined by veth pairs on one bridge, made by the test
and torn down after (root and iproute2 needed)."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path

SUBNET = "10.77.0"  # the hub is .1, the others .2, .3, ...


def available() -> str:
    """Why namespaces cannot be made here ("" if they can)."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "network namespaces need iproute2 (ip)"
    return ""


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@contextlib.contextmanager
def hosts(names: list[str]) -> Iterator[dict[str, tuple[str, str]]]:
    """Namespaces for ``names``: the first is the hub (it holds the bridge), the others
    are joined to it by a veth pair each. Yields name -> (namespace, IPv4 address)."""
    tag = uuid.uuid4().hex[:6]
    made: list[str] = []
    out: dict[str, tuple[str, str]] = {}
    try:
        for i, name in enumerate(names):
            ns = f"syn{tag}{i}"
            _ip("netns", "add", ns)
            made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
            out[name] = (ns, f"{SUBNET}.{i + 1}")
        hub = made[0]
        _ip("-n", hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", hub, "addr", "add", f"{SUBNET}.1/24", "dev", "br0")
        _ip("-n", hub, "link", "set", "br0", "up")
        for i, ns in enumerate(made[1:], start=2):
            near, far = f"v{tag}{i}a", f"v{tag}{i}b"
            _ip("link", "add", near, "type", "veth", "peer", "name", far)
            _ip("link", "set", near, "netns", ns)
            _ip("link", "set", far, "netns", hub)
            _ip("-n", hub, "link", "set", far, "master", "br0")
            _ip("-n", hub, "link", "set", far, "up")
            _ip("-n", ns, "addr", "add", f"{SUBNET}.{i}/24", "dev", near)
            _ip("-n", ns, "link", "set", near, "up")
        yield out
    finally:
        for ns in reversed(made):  # deleting a namespace deletes its veth ends too
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def netns_of(pid: int) -> int:
    """The network namespace a process is in (its inode)."""
    return os.stat(f"/proc/{pid}/ns/net").st_ino


def inode(ns: str) -> int:
    """A named namespace's inode (compare with :func:`netns_of`)."""
    return Path(f"/run/netns/{ns}").stat().st_ino


def listeners(port: int, ns: str | None = None) -> list[str]:
    """The IPv4 addresses listening on TCP ``port`` in namespace ``ns`` (None: this one)."""
    if ns is None:
        table = Path("/proc/net/tcp").read_text()
    else:
        table = subprocess.run(
            ["ip", "netns", "exec", ns, "cat", "/proc/net/tcp"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    found = []
    for line in table.splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        addr, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
            found.append(".".join(str(int(addr[i : i + 2], 16)) for i in (6, 4, 2, 0)))
    return found


def traffic_bytes(ns: str) -> int:
    """Bytes sent and received on a namespace's interfaces, its loopback aside."""
    import json

    links = json.loads(
        subprocess.run(
            ["ip", "-n", ns, "-s", "-j", "link", "show"], check=True, capture_output=True
        ).stdout
    )
    return sum(
        link["stats64"]["rx"]["bytes"] + link["stats64"]["tx"]["bytes"]
        for link in links
        if link["ifname"] != "lo"
    )
