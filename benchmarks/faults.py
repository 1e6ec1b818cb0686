"""Faults benchmark: central under fuzz with legitimate traffic beside it, central killed
and restarted, and a stalled reader; every figure from separate processes, in one run.

1. Legitimate stream alone, then the same stream while two fuzzing processes throw
   random frames at central as fast as they can (garbage, every frame kind with random
   fields, random and spoofed identities, new connections, 1 MB quiescence tokens):
   delivered / sent, the stream's p99 latency in both phases (their ratio is the
   fuzz's cost, measured side by side), central's peak resident memory.
2. Central SIGKILLed under two modules, then started again on the same address: how long
   the modules take to notice, and how long from the new central's start until both
   have rejoined and a message goes through.
3. A reader that never reads, subscribed beside a legitimate one, under a burst: what
   the legitimate one gets of it.
4. Faults that touch motion (``--motion``, the default; ``--no-motion`` skips it), each
   across processes in realtime: central frozen 3 s mid-carry (the largest command over
   the kind's limits), one carrier's controller frozen 2 s mid-carry (the change of the
   carriers' spacing), NaN, infinite and far-out values on each motion topic (how many
   reached a robot's motion), a module with 16 busy threads beside it for 30 s (false
   losses, both ways), and a one-process run recorded (its recorded span over its
   simulated span).
5. Connections without a key: 3,000 named connections from six processes, opened and
   closed beside one module that watches presence; central's resident memory before,
   while open and once closed, and the connect and disconnect notices sent to the
   connections (none of which watch) and to the watcher.

The last line of output is a JSON object. Run: ``python benchmarks/faults.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgpack
import zmq

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import ipc
from ipc import protocol as P


@ipc.message("bench.Tick")
class Tick:
    n: int


TICK = ipc.spec_of(Tick)
RATE = 2000  # legitimate messages a second


def start_central(address: str) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "ipc.central", "--address", address],
        stdout=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline() if proc.stdout else ""
    assert line.startswith("central: listening"), line
    return proc


def rss_peak_mb(pid: int, field: str = "VmHWM") -> float:
    """A process's peak resident memory in MB (``field="VmRSS"``: its present one)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return 0.0


# ------------------------------------------------------------------- fuzz


def _fuzz(address: str, seconds: float, seed: int, out) -> None:
    rng = random.Random(seed)
    ctx = zmq.Context()
    socks = []

    def new_sock() -> tuple[zmq.Socket, bytes]:
        s = ctx.socket(zmq.DEALER)
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.SNDHWM, 1000)
        s.setsockopt(zmq.RCVHWM, 10)  # never reads: central's queue for it fills
        ident = P.new_identity()
        s.setsockopt(zmq.ROUTING_ID, ident)
        s.connect(address)
        socks.append(s)
        return s, ident

    peers = [new_sock() for _ in range(8)]
    for s, ident in peers:
        s.send(P.HELLO + ident + msgpack.packb([f"fuzz-{seed}-{ident.hex()[:6]}", {}]))
    kinds = [P.HELLO, P.BYE, P.SUB, P.UNSUB, P.PUB, P.QUERY, P.RESP, P.IDLE, P.COUNTS]
    kinds += [P.WHO, P.QUIET, P.BEAT, P.ASKED, b"?"]
    big = b"t" * 1_000_000
    sent = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        s, ident = rng.choice(peers)
        r = rng.random()
        if r < 0.002:  # now and then a new connection, a huge token
            s, ident = new_sock()
            frame = P.QUIET + ident + big
        elif r < 0.2:
            frame = os.urandom(rng.randrange(0, 64))
        elif r < 0.3:  # another's identity
            frame = rng.choice(kinds) + os.urandom(16) + os.urandom(rng.randrange(0, 40))
        elif r < 0.5:
            header = P.pack_header(rng.randrange(2**40), rng.random(), rng.randrange(2**40))
            topic = rng.choice([TICK.topic, os.urandom(rng.randrange(1, 20))])
            frame = P.data_frame(
                rng.choice([P.PUB, P.QUERY, P.RESP]),
                ident,
                header,
                bytes((len(topic),)) + topic,
                rng.choice([b"", b"legit-rx", os.urandom(5)]),
                os.urandom(rng.randrange(0, 30)),
            )
        elif r < 0.6:
            frame = P.SUB + ident + os.urandom(rng.randrange(1, 30))
        elif r < 0.7:
            frame = P.IDLE + ident + msgpack.packb([rng.randrange(2**63), -1])
        else:
            frame = rng.choice(kinds) + ident + os.urandom(rng.randrange(0, 50))
        try:
            s.send(frame, zmq.NOBLOCK)
            sent += 1
        except zmq.Again:
            pass
    out.send(sent)
    for s in socks:
        s.close(0)
    ctx.term()


def _legit_tx(address: str, seconds: float, out) -> None:
    with ipc.Module("legit-tx", address) as tx:
        time.sleep(0.5)  # the receiver subscribed
        n = 0
        start = time.monotonic()
        while time.monotonic() - start < seconds:
            due = start + n / RATE
            if time.monotonic() < due:
                time.sleep(max(0.0, due - time.monotonic()))
            tx.publish(Tick(n))
            n += 1
        time.sleep(0.5)
        out.send(n)


def stream(address: str, seconds: float, fuzzers: int, central_pid: int) -> dict:
    got: list[int] = []
    lat: list[float] = []
    peak = [0.0]
    with ipc.Module("legit-rx", address) as rx:

        def on(m: Tick, e: ipc.Envelope) -> None:
            got.append(m.n)
            lat.append(e.received_at - e.sent_at)

        rx.subscribe(Tick, on)
        rx.listen(0.1)
        pipes, procs = [], []
        tx_r, tx_w = mp.Pipe(False)
        procs.append(mp.Process(target=_legit_tx, args=(address, seconds, tx_w)))
        for i in range(fuzzers):
            r, w = mp.Pipe(False)
            pipes.append(r)
            procs.append(mp.Process(target=_fuzz, args=(address, seconds + 0.5, i, w)))
        for p in procs:
            p.start()
        stop = threading.Event()

        def sample() -> None:
            while not stop.wait(0.1):
                peak[0] = max(peak[0], rss_peak_mb(central_pid))

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        deadline = time.monotonic() + seconds + 30
        sent = None
        while time.monotonic() < deadline:
            rx.listen(0.01)
            if sent is None and tx_r.poll():
                sent = tx_r.recv()
            if sent is not None and len(got) >= sent:
                break
        fuzzed = sum(r.recv() for r in pipes)
        for p in procs:
            p.join()
        stop.set()
        sampler.join()
        rx.listen(0.2)
    lat.sort()
    sent = sent or 1
    return {
        "sent": sent,
        "delivered": len(got),
        "in_order": got == sorted(got),
        "p99_ms": 1000 * lat[int(0.99 * (len(lat) - 1))] if lat else float("nan"),
        "fuzz_frames": fuzzed,
        "central_peak_rss_mb": max(peak[0], rss_peak_mb(central_pid)),
    }


# ------------------------------------------------------------- restart


def restart(address: str, central: subprocess.Popen) -> tuple[float, float]:
    with ipc.Module("tx", address) as tx, ipc.Module("rx", address) as rx:
        got: list[int] = []
        rx.subscribe(Tick, lambda m, e: got.append(m.n))

        def both() -> None:
            tx.listen(0.002)
            rx.listen(0.002)

        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            both()
        central.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        while not (tx.central_state == rx.central_state == "lost"):
            both()
        detect = time.monotonic() - killed
        central.wait()
        started = time.monotonic()
        new = start_central(address)
        n = 0
        while True:  # rejoined, and a message through
            both()
            if tx.central_state == "up" and rx.central_state == "up":
                tx.publish(Tick(n))
                n += 1
                t_wait = time.monotonic() + 0.05
                while time.monotonic() < t_wait and not got:
                    both()
                if got:
                    break
        recover = time.monotonic() - started
    new.terminate()
    new.wait()
    return detect, recover


# -------------------------------------------------------------- stalled


def stalled(address: str, burst: int) -> dict:
    ctx = zmq.Context.instance()
    ident = P.new_identity()
    sock = ctx.socket(zmq.DEALER)
    sock.setsockopt(zmq.ROUTING_ID, ident)
    sock.setsockopt(zmq.RCVHWM, 10)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(address)
    sock.send(P.HELLO + ident + msgpack.packb(["stalled", {}]))
    sock.send(P.SUB + ident + TICK.topic)
    beat = ctx.socket(zmq.DEALER)
    beat.setsockopt(zmq.ROUTING_ID, P.beat_id(ident))
    beat.setsockopt(zmq.LINGER, 0)
    beat.connect(address)
    stop = threading.Event()

    def beating() -> None:
        while not stop.wait(P.HEARTBEAT_PERIOD_S):
            beat.send(P.BEAT + ident, zmq.NOBLOCK)

    th = threading.Thread(target=beating, daemon=True)
    th.start()
    got: list[int] = []
    try:
        with ipc.Module("pub", address) as pub, ipc.Module("reader", address) as reader:
            reader.subscribe(Tick, lambda m, e: got.append(m.n))
            reader.listen(0.3)
            for i in range(burst):
                pub.publish(Tick(i))
                if i % 200 == 0:
                    reader.listen(0)
            deadline = time.monotonic() + 60
            while len(got) < burst and time.monotonic() < deadline:
                reader.listen(0.01)
    finally:
        stop.set()
        th.join()
        sock.close()
        beat.close()
    return {"sent": burst, "delivered": len(got), "in_order": got == list(range(len(got)))}


def motion_faults() -> dict:
    """Phase 4: what faults do to the robots' motion (the suite's scenarios, measured)."""
    from tests.behaviors.rig import Rig
    from tests.behaviors.test_bad_values import send_bad_values
    from tests.behaviors.test_faults import freeze_mid_carry, scenario, spacing_change
    from tests.conftest import Processes
    from tests.ipc.test_presence import busy_module_losses
    from tests.syndicate.test_run import TREE, run

    out: dict = {}
    procs = Processes()
    folder = Path(tempfile.mkdtemp(prefix="syn-motion-"))
    try:
        with Rig(procs, folder, scenario(), mode="realtime") as rig:
            freeze_mid_carry(rig, rig.children["central"].pid, 3.0)
            world = rig.world()
        out["freeze_central_max_command_over_limit"] = world.max_command_over_limit
        out["freeze_central_formation_mm"] = round(world.max_formation_deviation * 1000, 3)
        out["freeze_central_collisions"] = world.collisions
        print(f"central frozen 3 s: {out}", flush=True)
        with Rig(procs, folder, scenario(), mode="realtime") as rig:
            freeze_mid_carry(rig, rig.children["c1.controller"].pid, 2.0)
            poses = list(rig.poses)
        out["freeze_controller_formation_mm"] = round(spacing_change(poses) * 1000, 3)
        print(f"controller frozen 2 s: {out['freeze_controller_formation_mm']} mm", flush=True)
        out["bad_values_integrated"] = send_bad_values(procs, folder).integrated
        print(f"bad values integrated: {out['bad_values_integrated']}", flush=True)
        central = procs.start("-m", "ipc.central", "--address", f"ipc://{folder}/central")
        assert central.stdout is not None and central.stdout.readline().startswith("central:")
        lost, said = busy_module_losses(procs, f"ipc://{folder}/central", 30.0)
        out["false_losses_16_busy_threads"] = len(lost) + int(said.split()[-1])
        print(f"16 busy threads: {out['false_losses_16_busy_threads']} false losses", flush=True)
        record, report = folder / "run.mcap", folder / "report.json"
        run(str(TREE), "--placement", "one", "--record", str(record), "--report", str(report))
        out["recording_coverage"] = json.loads(report.read_text())["recording"]["coverage"]
        print(f"recording coverage: {out['recording_coverage']}", flush=True)
    finally:
        procs.stop_all()
        shutil.rmtree(folder, ignore_errors=True)
    return out


def connections(openers: int = 6, each: int = 500) -> dict:
    """Phase 5: what 3,000 connections cost central, and whom their comings are told to."""
    from tests.conftest import Processes

    procs = Processes()
    folder = Path(tempfile.mkdtemp(prefix="syn-conns-"))
    address = f"ipc://{folder}/central"
    try:
        central = procs.start("-m", "ipc.central", "--address", address)
        assert central.stdout is not None and central.stdout.readline().startswith("central:")
        watcher = ipc.Module("watcher", address, presence=True)
        told: list[str] = []
        watcher.on_connect(told.append)
        watcher.on_disconnect(told.append)
        time.sleep(1.0)
        before = rss_peak_mb(central.pid, "VmRSS")
        started = [
            procs.start("-m", "tests.ipc.many_connections", address, str(each), "--names", f"n{k}")
            for k in range(openers)
        ]
        for o in started:
            line = o.stdout.readline()
            assert line.startswith(f"open {each} welcomed {each}"), line
        watcher.listen(0.5)
        during = rss_peak_mb(central.pid, "VmRSS")
        notices = 0
        for o in started:
            o.stdin.write("\n")
            o.stdin.flush()
        for o in started:
            notices += int(o.stdout.readline().split()[-1])
        deadline = time.monotonic() + 20
        after = rss_peak_mb(central.pid, "VmRSS")
        while time.monotonic() < deadline and len(told) < 2 * openers * each:
            watcher.listen(0.2)
        while time.monotonic() < deadline and after > before + 5:
            time.sleep(0.5)
            after = rss_peak_mb(central.pid, "VmRSS")
        watcher.close()
        return {
            "central_rss_mb_before_connections": round(before, 1),
            "central_rss_mb_with_3000_connections": round(during, 1),
            "central_rss_mb_after_3000_connections": round(after, 1),
            "connect_notices_to_3000_not_watching": notices,
            "connect_notices_to_the_watcher": len(told),
        }
    finally:
        procs.stop_all()
        shutil.rmtree(folder, ignore_errors=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="each stream phase")
    parser.add_argument("--burst", type=int, default=150_000, help="the stalled-reader burst")
    parser.add_argument(
        "--motion", action=argparse.BooleanOptionalAction, default=True, help="phase 4"
    )
    args = parser.parse_args()
    folder = tempfile.mkdtemp(prefix="syn-faults-")
    address = f"ipc://{folder}/central"
    central = start_central(address)
    try:
        quiet = stream(address, args.seconds, 0, central.pid)
        print(f"quiet: {quiet}", flush=True)
        fuzzed = stream(address, args.seconds, 2, central.pid)
        print(f"under fuzz: {fuzzed}", flush=True)
        detect, recover = restart(address, central)
        print(f"central lost noticed in {detect:.3f} s; recovered {recover:.3f} s after restart")
        central = start_central(address)
        st = stalled(address, args.burst)
        print(f"stalled reader beside: {st}", flush=True)
    finally:
        central.terminate()
        central.wait()
        shutil.rmtree(folder, ignore_errors=True)
    result = {
        "fuzz_frames": fuzzed["fuzz_frames"],
        "fuzz_frames_per_s": round(fuzzed["fuzz_frames"] / args.seconds),
        "legit_delivered_ratio": round(fuzzed["delivered"] / fuzzed["sent"], 4),
        "legit_in_order": fuzzed["in_order"],
        "legit_p99_ms_quiet": round(quiet["p99_ms"], 2),
        "legit_p99_ms_under_fuzz": round(fuzzed["p99_ms"], 2),
        "p99_under_fuzz_over_quiet": round(fuzzed["p99_ms"] / quiet["p99_ms"], 2),
        "central_peak_rss_mb": round(fuzzed["central_peak_rss_mb"], 1),
        "central_loss_detect_s": round(detect, 3),
        "central_recover_s": round(recover, 3),
        "stalled_reader_other_delivery_ratio": round(st["delivered"] / st["sent"], 4),
    }
    met = (
        result["legit_delivered_ratio"] == 1.0
        and result["central_peak_rss_mb"] <= 100
        and result["central_loss_detect_s"] <= 1
        and result["central_recover_s"] <= 2
        and result["stalled_reader_other_delivery_ratio"] == 1.0
    )
    c = connections()
    print(f"connections: {c}", flush=True)
    result.update(c)
    met = met and c["central_rss_mb_after_3000_connections"] <= 60
    if args.motion:
        m = motion_faults()
        result.update(m)
        met = met and (
            m["freeze_central_max_command_over_limit"] <= 1.0 + 1e-6
            and m["freeze_controller_formation_mm"] <= 5
            and m["bad_values_integrated"] == 0
            and m["false_losses_16_busy_threads"] == 0
            and m["recording_coverage"] >= 0.999
        )
    result["targets_met"] = met
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
