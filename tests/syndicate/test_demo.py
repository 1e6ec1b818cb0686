"""The whole wing-ladder assembly as 23 processes in lockstep, and its supervision."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from syndicate.fleet import holds
from syndicate.launcher import Stack
from syndicate.report import comparable
from syndicate.world import load_world
from tests import netns
from tests.conftest import ROOT


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc: no extra dependency)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, stack = [], [pid]
    while stack:
        for c in children.get(stack.pop(), []):
            out.append(c)
            stack.append(c)
    return out


def alive(pids: list[int]) -> list[int]:
    left = []
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            left.append(p)
    return left


def demo(*args: str, prefix: tuple[str, ...] = ()) -> subprocess.Popen:
    return subprocess.Popen(
        [*prefix, sys.executable, "-m", "syndicate.cli", "demo", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_holds_come_from_the_spar_length() -> None:
    assert holds(3.3) == pytest.approx([-0.825, 0.825])
    assert len(holds(5.0)) == 3 and holds(5.0)[1] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="length must be > 0"):
        holds(0)


@pytest.fixture(scope="module")
def faithful(grouped) -> tuple[dict, str]:
    """The run of the 23-process demo, shared by the tests that read its report (run side
    by side with the other placements', see :func:`grouped`)."""
    return grouped["separate"][:2]


@pytest.mark.timeout(900)
def test_the_23_process_demo_assembles_the_wing_ladder(faithful) -> None:
    data, out = faithful
    assert data["ok"] and data["processes"] == 23
    assert data["ribs_installed"] == 5
    ribs = {f"rib-{i}" for i in range(1, 6)}
    assert set(data["rib_errors_mm"]) == ribs == set(data["rib_errors_deg"])
    assert max(data["rib_errors_mm"].values()) <= 1.0
    assert max(data["rib_errors_deg"].values()) <= 0.1
    for spar in ("front-spar", "rear-spar"):  # spar positioning, within tight tolerances
        assert data["spar_errors_mm"][spar] <= 1.0 and data["spar_errors_deg"][spar] <= 0.1
    assert data["max_formation_deviation_mm"] <= 1.0
    assert data["max_holder_disagreement_mm"] <= 1.0
    assert data["unintended_collisions"] == 0 and data["collisions"] == []
    # The default world is the one tuned by hand: its steps and figures stay exactly as
    # they were before lanes and routes could be derived (the factory file sets them).
    assert data["shuffles"] == 2 and data["floor_waits"] == 0
    # 720.12 s since headings are wrapped to (-pi, pi] (720.2 s before: a shuffle 0.1 s longer)
    assert data["sim_seconds"] == pytest.approx(720.12)
    # Every trip through the intersection was granted (the catcher's, the shuffled carriers').
    assert data["intersections"]["Intersection1"]["passages"] >= 3
    ages = data["pose_age_ms"]
    assert ages["samples"] > 0 and ages["p99"] > 0
    # The tail split into its three parts: each a time, together the tail's mean age (at
    # least its p99, at most its max; the report's figures are rounded to the microsecond).
    tail = ages["tail"]
    assert min(tail.values()) >= -0.001
    assert ages["p99"] - 0.01 <= sum(tail.values()) <= ages["max"] + 0.01
    # What the machine's processors did meanwhile: 23 processes kept them busy.
    assert data["cpu"]["cores"] >= 1 and 10.0 <= data["cpu"]["busy_pct"] <= 100.0
    assert 0.0 <= data["cpu"]["steal_pct"] < 100.0
    # The fleet table at the end: the spars still held, the shuffled carriers parked.
    table = {r["name"]: r for r in data["robots"]}
    holders: dict[str, int] = {}
    for r in table.values():
        if r["carrying"]:
            holders[r["carrying"]] = holders.get(r["carrying"], 0) + 1
            assert r["workspace"] == "Station1" and not r["free"]
    assert holders == {"rear-spar": 2, "front-spar": 2}
    parked = [r for r in table.values() if r["kind"] == "spar-carrier" and not r["carrying"]]
    assert len(parked) == 1 and parked[0]["free"] and parked[0]["workspace"] == "Parking1"
    assert table["rib-carrier-1"]["carrying"] == "" and table["rib-carrier-1"]["free"]
    steps = {(s["step"], s["detail"]): s for s in data["per_step"]}
    assert all(s["state"] == "done" for s in steps.values())
    for rib in ribs:
        for step in ("rib retrieval", "post attachment", "rib insertion"):
            assert (step, rib) in steps
    shuffles = [s for s in data["per_step"] if s["step"] == "carrier shuffle"]
    assert len(shuffles) == data["shuffles"]
    # The steps overlap: the front spar is fetched while the rear one is carried, the first
    # rib while the spars are, and each next rib while the catcher shuffles and attaches.
    carry_rear = steps[("carrying in formation", "rear-spar")]
    assert steps[("spar retrieval", "front-spar")]["sim_start"] < carry_rear["sim_end"]
    assert steps[("rib retrieval", "rib-1")]["sim_start"] < carry_rear["sim_end"]
    for i in range(2, 6):
        rib = f"rib-{i}"
        fetch, attach = steps[("rib retrieval", rib)], steps[("post attachment", rib)]
        prep = [s for s in shuffles if s["detail"].endswith(f" at {rib}")] or [attach]
        assert fetch["sim_start"] < attach["sim_end"] and prep[0]["sim_start"] < fetch["sim_end"]
    # Each rib is inserted after the one before it (no rib passes one in place).
    ends = [steps[("rib insertion", f"rib-{i}")]["sim_end"] for i in range(1, 6)]
    assert ends == sorted(ends)
    assert "ok rib insertion: rib-5" in out
    # lockstep is deterministic: the simulated time of the run is fixed
    assert data["sim_seconds"] == pytest.approx(data["steps"] * 0.02)


def _placed(pid: int, spaces: dict[int, str]) -> dict[str, str]:
    """Which namespace (by the test's names) each of a run's processes is in."""
    seen = {}
    for k in descendants(pid):
        try:
            cmd = Path(f"/proc/{k}/cmdline").read_text().split("\x00")
            where = spaces.get(netns.netns_of(k), "elsewhere")
        except OSError:
            continue
        if "-m" not in cmd or cmd[0] in ("ip", "env"):
            continue
        module = cmd[cmd.index("-m") + 1]
        name = cmd[cmd.index("--robot") + 1] if "--robot" in cmd else module
        seen[name] = where
    return seen


def _thread_cpus(pid: int, module: str, samples: int = 10) -> tuple[set[str], int]:
    """The CPUs each thread of the run's ``module`` process may run on (as /proc lists
    them, e.g. "1" or "0-1"), over a few looks once it has started its threads (before,
    it is importing what it runs), and its most threads."""
    allowed: set[str] = set()
    most = 0
    deadline = time.monotonic() + 120
    while samples and time.monotonic() < deadline:
        for k in descendants(pid):
            try:
                if module not in Path(f"/proc/{k}/cmdline").read_text():
                    continue
                tasks = list(Path(f"/proc/{k}/task").iterdir())
                if len(tasks) < 4:  # ZeroMQ's threads not started yet
                    continue
                for t in tasks:
                    status = (t / "status").read_text()
                    allowed.add(status.split("Cpus_allowed_list:")[1].split()[0])
            except (OSError, IndexError):
                continue
            most = max(most, len(tasks))
            samples -= 1
        time.sleep(0.5)
    return allowed, most


@pytest.fixture(scope="module")
def grouped(tmp_path_factory) -> dict[str, tuple[dict, str, dict]]:
    """The default world's three placements, the 23 processes, per-robot and one-process,
    run at the same time (two cores, none of them kept busy alone): their reports. (The
    process a core is compared with one process on a planned run of another world:
    tests/planner/test_runs.py.)

    Where the machine can make network namespaces, the per-robot run spans three hosts
    with CURVE on: central in one, the launcher, simulator and leader in another, the
    robots' processes in a third (tests/netns.py). Its third item says where each
    process ran, and whether this host's own namespace could reach central."""
    runs = {}
    with contextlib.ExitStack() as cleanup:
        hosts = cleanup.enter_context(netns.hosts(HOSTS)) if not netns.available() else None
        for placement in ("separate", "per-robot", "one"):
            report = tmp_path_factory.mktemp(placement) / "report.json"
            args: tuple[str, ...] = ("--report", str(report), "--placement", placement)
            prefix: tuple[str, ...] = ()
            if hosts and placement == "per-robot":
                (c_ns, c_ip), (s_ns, _), (r_ns, _) = (hosts[h] for h in HOSTS)
                args += ("--curve", "--central", f"tcp://{c_ip}:1381")
                args += ("--host", f"central=ip netns exec {c_ns}")
                args += ("--host", f"robots=ip netns exec {r_ns}")
                prefix = ("ip", "netns", "exec", s_ns)
            runs[placement] = (report, demo(*args, prefix=prefix))
        cpus = _thread_cpus(runs["one"][1].pid, "syndicate.allinone")
        placed: dict[str, str] = {}
        listening: dict[str, list[str]] = {}
        traffic: dict[str, int] = {}
        if hosts:
            spaces = {netns.inode(ns): h for h, (ns, _) in hosts.items()}
            proc = runs["per-robot"][1]
            while proc.poll() is None:
                placed.update(_placed(proc.pid, spaces))
                if "ipc.central" in placed and not listening:
                    time.sleep(2.0)  # central is listening by now
                    listening = {h: netns.listeners(1381, ns) for h, (ns, _) in hosts.items()}
                    listening["this host"] = netns.listeners(1381)
                time.sleep(1.0)
            traffic = {h: netns.traffic_bytes(ns) for h, (ns, _) in hosts.items()}
        out = {}
        for placement, (report, p) in runs.items():
            stdout, stderr = p.communicate(timeout=850)
            print(stdout, stderr[-3000:])
            assert p.returncode == 0
            extra = (
                {"placed": placed, "listening": listening, "traffic": traffic}
                if placement == "per-robot"
                else {"cpus": cpus}
                if placement == "one"
                else {}
            )
            out[placement] = (json.loads(report.read_text()), stdout, extra)
    return out


HOSTS = ["central", "system", "robots"]


@pytest.mark.timeout(900)
@pytest.mark.parametrize(
    ("placement", "count"),
    [("per-robot", 9), ("one", 1)],
)
def test_other_placements_give_the_same_report(faithful, grouped, placement, count) -> None:
    report, out, _ = grouped[placement]
    assert f"starting {count} processes ({placement}, lockstep)" in out
    assert comparable(report) == comparable(faithful[0])


@pytest.mark.timeout(900)
def test_the_one_process_system_runs_bound_to_one_cpu_in_lockstep(grouped) -> None:
    """Its threads (the modules', the simulator's clock, central's, ZeroMQ's I/O threads,
    and those an import started before the binding) all on one CPU."""
    allowed, threads = grouped["one"][2]["cpus"]
    assert threads >= 4
    assert len(allowed) == 1 and next(iter(allowed)).isdigit(), allowed


@pytest.mark.timeout(900)
@pytest.mark.skipif(bool(netns.available()), reason=netns.available() or "")
def test_the_per_robot_run_spans_three_hosts_with_curve(grouped) -> None:
    report, out, extra = grouped["per-robot"]
    assert "starting 9 processes (per-robot, lockstep)" in out
    robots = [r["name"] for r in report["robots"]]
    placed = extra["placed"]
    assert placed["ipc.central"] == "central"
    assert placed["simulator"] == placed["syndicate.leader"] == "system"
    assert {r: placed[r] for r in robots} == dict.fromkeys(robots, "robots")
    # Central listened on the hosts' network alone, and the traffic crossed their links.
    assert extra["listening"] == {
        "central": [f"{netns.SUBNET}.1"],
        "system": [],
        "robots": [],
        "this host": [],
    }
    assert extra["traffic"]["system"] > 1e6 and extra["traffic"]["robots"] > 1e6
    print(extra["traffic"])


@pytest.mark.timeout(200)
def test_a_child_killed_mid_run_stops_the_demo_non_zero_naming_it() -> None:
    p = demo()
    try:
        kids = _wait_assembling(p)
        victim = next(
            k
            for k in kids
            if "spar-carrier-2" in Path(f"/proc/{k}/cmdline").read_text()
            and "\x00--part\x00behaviors\x00" in Path(f"/proc/{k}/cmdline").read_text()
        )
        os.kill(victim, signal.SIGKILL)
        code = p.wait(timeout=60)
        err = p.stderr.read()
        print(err)
        assert code == 1
        assert "process 'spar-carrier-2.behaviors' exited with code -9" in err
        # Every process's log is kept for reading (the run's folder itself is gone).
        kept = Path(err.split("every process's log is kept in ")[1].split()[0])
        try:
            assert (kept / "spar-carrier-2.behaviors.log").exists()
            assert (kept / "leader.log").exists() and (kept / "simulator.log").exists()
        finally:
            shutil.rmtree(kept, ignore_errors=True)
        time.sleep(0.5)
        assert alive(kids) == []  # no orphans
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


@pytest.mark.timeout(200)
def test_ctrl_c_stops_every_process_within_five_seconds() -> None:
    p = demo()
    try:
        kids = _wait_assembling(p)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        code = p.wait(timeout=30)
        took = time.monotonic() - t0
        print(f"stopped in {took:.2f} s", p.stderr.read())
        assert code == 130
        assert took < 5.0
        assert alive(kids) == []
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def _wait_assembling(p: subprocess.Popen) -> list[int]:
    """Read the demo's output until all its processes are up; returns their pids (the 23
    and central, at least)."""
    deadline = time.monotonic() + 120
    line = ""
    while "assembling" not in line:
        line = p.stdout.readline()
        assert line or p.poll() is None, p.stderr.read()
        assert time.monotonic() < deadline
    kids = descendants(p.pid)
    assert len(kids) >= 24
    return kids


@pytest.mark.timeout(200)
def test_sigterm_stops_every_process_and_removes_the_folder() -> None:
    p = demo()
    try:
        kids = _wait_assembling(p)
        folders = {Path(f"/proc/{k}/environ").read_bytes() for k in kids[:1]}
        t0 = time.monotonic()
        p.send_signal(signal.SIGTERM)
        code = p.wait(timeout=30)
        err = p.stderr.read()
        assert code == 143 and "terminated; stopped every process" in err
        assert time.monotonic() - t0 < 5.0
        time.sleep(0.3)
        assert alive(kids) == []
        # The run's folder (its sockets, its logs) is gone too.
        env = next(iter(folders)).split(b"\0")
        central = next(v for v in env if v.startswith(b"SYNDICATE_CENTRAL="))
        folder = Path(central.split(b"=", 1)[1].decode()[len("ipc://") :]).parent
        assert not folder.exists()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


@pytest.mark.timeout(200)
def _run_folders(pids: list[int]) -> set[Path]:
    """The launcher's run folders (``syn-*`` in the temporary directory) named on these
    processes' command lines."""
    out = set()
    for pid in pids:
        try:
            line = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        out.update(Path(m) for m in re.findall(r"(/[^\s]*/syn-[A-Za-z0-9_]+)", line))
    return out


def test_children_die_with_the_launcher_even_when_it_is_killed() -> None:
    p = demo()
    folders: set[Path] = set()
    try:
        kids = _wait_assembling(p)
        folders = _run_folders(kids)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=10)
        deadline = time.monotonic() + 10
        while alive(kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert alive(kids) == []
    finally:
        for k in alive(descendants(p.pid)):
            os.kill(k, signal.SIGKILL)
        # A launcher killed outright cannot remove its folder: the test does.
        for f in folders:
            shutil.rmtree(f, ignore_errors=True)


@pytest.mark.timeout(200)
def test_a_simulator_stopped_before_the_end_is_named_not_waited_for() -> None:
    # A forged stop cannot do it any more (central's permissions refuse it:
    # tests/syndicate/test_attack.py), so a simulator process that exits 0 at once stands
    # for one stopped early: the launcher names it a death once the grace is over.
    from syndicate.launcher import ChildDied, Stack

    stack = Stack({"robots": []})
    try:
        stack.children["simulator"] = subprocess.Popen([sys.executable, "-c", "pass"])
        stack.children["simulator"].wait()
        stack._started = True
        stack.check(finish_grace=0.5)  # within its grace: a run that may be finishing
        time.sleep(0.6)
        with pytest.raises(ChildDied, match="it exited before the run was over"):
            stack.check(finish_grace=0.5)
        assert stack.failed
        stack.failed = False  # nothing worth keeping: no logs to copy out at close
    finally:
        stack.children.clear()
        stack.close()


def test_central_is_inside_the_one_process_system_in_lockstep_alone() -> None:
    """Where central runs (Stack.central_inside): inside `one` in lockstep; a process of
    its own in realtime (its restart policy, no GIL shared with what it routes), with
    CURVE, with other hosts, and in the other placements."""
    scenario = load_world().scenario()
    cases = {
        ("one", "lockstep", False, False): True,
        ("one", "realtime", False, False): False,
        ("one", "lockstep", True, False): False,
        ("one", "lockstep", False, True): False,
        ("per-robot", "lockstep", False, False): False,
        ("separate", "lockstep", False, False): False,
    }
    got = {}
    for placement, mode, curve, hosts in cases:
        stack = Stack(
            scenario,
            placement=placement,
            mode=mode,
            executives=True,
            curve=curve,
            hosts={"central": ("true",)} if hosts else None,
        )
        got[placement, mode, curve, hosts] = stack.central_inside
        shutil.rmtree(stack.dir)
    assert got == cases
    # Where the one-process system runs is checked before anything is made.
    with pytest.raises(ValueError, match=r"cpu: expected auto, none or a CPU's index"):
        Stack(scenario, placement="one", cpu="both")
