"""Demo benchmark: the whole wing-ladder assembly (both spars, five ribs) as 23 processes.

- lockstep: wall time and real-time factor of the 23-process run, side by side
  with the same run in one process (the same report, with no process hops),
  as a ratio; and against the lockstep floor for the same processes
  (``benchmarks/floor.py``: a bare pyzmq tick/answer loop, 22 answerers),
  measured in the same run between the rounds: ``floor_rtf`` and
  ``lockstep_over_floor`` (issue #16's target: at least 0.4);
- realtime, with central recording every message to MCAP (``--no-record``: without):
  pose age at the controllers and the formation deviation of the carrying groups,
  collisions and the ribs installed; beside it, in the same minutes, the realtime
  floor (``benchmarks/floor.py``'s ``PoseAgeFloor``: a pose's path through a bare
  pyzmq broker, nothing of ours on it): ``realtime_floor_pose_age_ms_p99`` and
  ``realtime_pose_age_over_floor_p99``; and what the machine did meanwhile (the run
  report's ``cpu``: busy and stolen time) and the pose path's priority
  (``realtime_control_nice``; ``--control-nice -5`` raises it, where permitted;
  ``--control-fifo 10`` puts it under SCHED_FIFO). ``--load N`` runs N other processes
  that each keep a core busy for the whole realtime run (``realtime_load_spinners``), so
  that the quiet and the loaded figures are each one command.

The last line of output is a JSON object. Run: ``python benchmarks/demo.py``
(about 15 minutes: the realtime run takes the assembly's 12 simulated minutes).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing as mp
import os
import sys
import tempfile
from collections.abc import Iterator

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.floor import PoseAgeFloor, floor_rtf
from syndicate.launcher import Stack
from syndicate.messages import Progress, Report
from syndicate.report import comparable
from syndicate.world import load_world

# Every process of the run but the simulator answers each step: 22 answerers.
FLOOR_ANSWERERS = 22


def _spin() -> None:
    while True:
        pass


@contextlib.contextmanager
def spinners(n: int) -> Iterator[None]:
    """``n`` processes, each keeping a core busy at the ordinary priority, for the block."""
    procs = [mp.get_context("spawn").Process(target=_spin, daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.join()


def run(
    mode: str,
    placement: str = "separate",
    record: str = "",
    seed: int | None = None,
    control_nice: int = 0,
    control_fifo: int = 0,
) -> tuple[dict, dict]:
    """One run of the default world: its report as the leader sent it, and what the
    benchmark measured beside it (``cpu``, ``floor_pose_age_ms``, and the pose path's
    ``control_nice`` and ``control_fifo``), kept apart so that reports compare whole."""
    scenario = load_world().scenario(seed=seed)
    with Stack(
        scenario,
        mode=mode,
        placement=placement,
        executives=True,
        client="bench",
        record=record,
        control_nice=control_nice,
        control_fifo=control_fifo,
    ) as stack:
        got: list[dict] = []
        stack.bus.subscribe(Report, lambda m, e: got.append(json.loads(m.json)))
        stack.bus.subscribe(
            Progress,
            lambda m, e: (
                m.state == "done"
                and print(f"  {m.sim_time:7.1f} s {m.step}: {m.detail}", flush=True)
            ),
        )
        # Realtime: the floor's processes see the same moments as the run's.
        floor = None
        if mode == "realtime":
            rate = scenario["settings"]["pose_rate_hz"]
            floor = PoseAgeFloor(rate_hz=rate, nice=control_nice, fifo=control_fifo)
            floor.start()
        stack.start()
        # Read while the run is on (the simulator is gone once the report is in; the
        # one-process placement has none: None).
        measured = {
            "control_nice": stack.nice_of("simulator"),
            "control_fifo": stack.fifo_of("simulator"),
        }
        try:
            while not got:
                stack.bus.listen(0.1)
                stack.check()
        finally:
            ages = floor.stop() if floor else {}
        measured.update(cpu=stack.cpu_load(), floor_pose_age_ms=ages)
        return got[0], measured


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=1, help="lockstep rounds (the best is kept)")
    ap.add_argument("--no-realtime", action="store_true", help="skip the realtime run")
    ap.add_argument("--no-lockstep", action="store_true", help="only the realtime run")
    ap.add_argument(
        "--no-record", action="store_true", help="realtime without recording (MCAP) at central"
    )
    ap.add_argument(
        "--seed",
        type=int,
        default=None,
        help="realtime: parts off their slots as with the command line's --seed "
        "(default: exactly on them)",
    )
    ap.add_argument(
        "--control-fifo",
        type=int,
        default=0,
        help="realtime: a pose's path under SCHED_FIFO at this priority (1-99, where permitted)",
    )
    ap.add_argument(
        "--control-nice",
        type=int,
        default=0,
        help="realtime: the nice value of a pose's path (below 0 raises it, where permitted)",
    )
    ap.add_argument(
        "--load",
        type=int,
        default=0,
        help="realtime: N other processes keeping a core busy each, for the whole run",
    )
    args = ap.parse_args()
    if args.load < 0:
        ap.error(f"--load: a number of processes, 0 or more, got {args.load}")
    lock, one, floors = [], [], []
    result: dict = {}
    for r in range(0 if args.no_lockstep else args.rounds):
        floors.append(floor_rtf(2000, FLOOR_ANSWERERS))  # the same processes, nothing done
        for placement, runs in (("separate", lock), ("one", one)):
            print(f"lockstep round {r + 1}, {placement}:", flush=True)
            rep, _ = run("lockstep", placement)
            runs.append(rep)
            print(
                f"lockstep round {r + 1} ({placement}): {rep['sim_seconds']:.2f} s simulated "
                f"in {rep['wall_seconds']:.2f} s wall, {rep['ribs_installed']} ribs",
                flush=True,
            )
    if not args.no_lockstep:
        floors.append(floor_rtf(2000, FLOOR_ANSWERERS))
        result.update(lockstep_figures(lock, one, floors))
    if not args.no_realtime:
        print("realtime:", flush=True)
        with tempfile.TemporaryDirectory() as d, spinners(args.load):
            record = "" if args.no_record else f"{d}/realtime.mcap"
            rt, measured = run(
                "realtime",
                record=record,
                seed=args.seed,
                control_nice=args.control_nice,
                control_fifo=args.control_fifo,
            )
        print(
            f"realtime: {rt['sim_seconds']:.1f} s; formation deviation "
            f"{rt['max_formation_deviation_mm']:.3f} mm; collisions {rt['unintended_collisions']}"
        )
        result.update(
            realtime_recorded=not args.no_record,
            realtime_pose_age_ms_p50=rt["pose_age_ms"].get("p50"),
            realtime_pose_age_ms_p99=rt["pose_age_ms"].get("p99"),
            # Of the age, the time in the controller's own process (arrival to handler).
            realtime_pose_wait_ms_p99=rt["pose_age_ms"].get("wait_p99"),
            # The poses past the p99, their time split: simulator, bus, controller (means).
            realtime_pose_tail_ms=rt["pose_age_ms"].get("tail"),
            realtime_max_formation_deviation_mm=rt["max_formation_deviation_mm"],
            realtime_max_rib_error_mm=max(rt["rib_errors_mm"].values(), default=None),
            realtime_ribs_installed=rt["ribs_installed"],
            realtime_unintended_collisions=rt["unintended_collisions"],
            realtime_ok=rt["ok"],
            # The same path with nothing of ours on it, in the same minutes (floor.py).
            realtime_floor_pose_age_ms_p50=measured["floor_pose_age_ms"].get("p50"),
            realtime_floor_pose_age_ms_p99=measured["floor_pose_age_ms"].get("p99"),
            realtime_pose_age_over_floor_p99=(
                round(rt["pose_age_ms"]["p99"] / measured["floor_pose_age_ms"]["p99"], 2)
                if measured["floor_pose_age_ms"] and rt["pose_age_ms"]
                else None
            ),
            realtime_control_nice=measured["control_nice"],
            realtime_control_fifo=measured["control_fifo"],
            realtime_load_spinners=args.load,
            realtime_cpu_busy_pct=measured["cpu"].get("busy_pct"),
            realtime_cpu_steal_pct=measured["cpu"].get("steal_pct"),
        )
    print(json.dumps(result))


def lockstep_figures(lock: list[dict], one: list[dict], floors: list[float]) -> dict:
    """The lockstep rounds' figures: the best of each placement, beside the best floor."""
    best = min(lock, key=lambda r: r["wall_seconds"])
    best_one = min(one, key=lambda r: r["wall_seconds"])
    return {
        "lockstep_wall_s": best["wall_seconds"],
        "lockstep_sim_s": best["sim_seconds"],
        "lockstep_rtf": round(best["sim_seconds"] / best["wall_seconds"], 2),
        "one_process_wall_s": best_one["wall_seconds"],
        "lockstep_rtf_vs_one_process": round(best_one["wall_seconds"] / best["wall_seconds"], 2),
        "lockstep_ribs_installed": best["ribs_installed"],
        "lockstep_unintended_collisions": best["unintended_collisions"],
        "lockstep_max_formation_deviation_mm": best["max_formation_deviation_mm"],
        "lockstep_same_report_as_one_process": comparable(best) == comparable(best_one),
        "floor_rtf": round(max(floors), 2),
        "lockstep_over_floor": round(best["sim_seconds"] / best["wall_seconds"] / max(floors), 3),
        "processes": 23,
    }


if __name__ == "__main__":
    main()
