"""The planning layer: makespan against its lower bound and the sequential baseline,
planning time as the problem grows, and (with --run) a 3-ladder, 21-robot lockstep run
against the lockstep floor for as many processes.

Run: ``python benchmarks/planner.py [--run]``. Last line: a JSON object with
``makespan_over_lower_bound`` (3 ladders; and with a second rib-carrier in each
cell, ``makespan_over_lower_bound_two_rib_carriers``), ``speedup_vs_sequential``,
``plan_seconds_10_ladders`` and, with --run, ``lockstep_rtf_21_robots`` and
``floor_rtf_21_robots``; with --plan-vs-run, ``plan_vs_run_error`` and the other fields of
benchmarks/plan_vs_run.py.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from syndicate.planner import greedy, improve, lower_bound, make_problem, sequential_makespan
from syndicate.planner.validity import problems
from syndicate.site import generate_site
from syndicate.world import load_world

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.floor import floor_rtf  # noqa: E402


def planning(sizes=(1, 3, 10, 30), budget=2.0, world=None, label="") -> dict:
    out = {}
    for n in sizes:
        t0 = time.monotonic()
        problem = make_problem(generate_site(n, world))
        first = greedy(problem)  # the anytime planner's plan at once
        at_once = time.monotonic() - t0
        p = improve(problem, first, budget)
        took = time.monotonic() - t0
        bad = problems(problem, p)
        bound, seq = lower_bound(problem), sequential_makespan(problem)
        out[n] = {
            "robots": len(problem.robots),
            "steps": len(problem.steps),
            "plan_seconds": round(took, 3),
            "feasible_plan_seconds": round(at_once, 3),
            "feasible_makespan_s": round(first.makespan, 1),
            "solver": f"{p.solver} {p.status}".strip(),
            "makespan_s": round(p.makespan, 1),
            "lower_bound_s": round(bound, 1),
            "sequential_s": round(seq, 1),
            "valid": not bad,
        }
        print(
            f"{n:3} ladders, {len(problem.robots):3} robots{label}: feasible in {at_once:5.2f} s, "
            f"planned in {took:6.2f} s "
            f"({out[n]['solver']}), makespan {p.makespan:7.1f} s, bound {bound:7.1f} s, "
            f"sequential {seq:8.1f} s, valid {not bad}",
            flush=True,
        )
    return out


def two_rib_carriers(tmp: Path):
    """The default world with a second rib-carrier (each cell of a generated site has it)."""
    roster = json.loads((ROOT / "syndicate" / "data" / "roster.json").read_text())
    roster["robots"][1]["count"] = 2
    (tmp / "roster.json").write_text(json.dumps(roster))
    return load_world(directory=tmp)


def run_three(tmp: Path) -> dict:
    report = tmp / "report.json"
    t0 = time.monotonic()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "syndicate.cli",
            "demo",
            "--ladders",
            "3",
            "--placement",
            "per-robot",
            "--report",
            str(report),
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
        timeout=3600,
    )
    wall = time.monotonic() - t0
    data = json.loads(report.read_text())
    return {"report": data, "wall": wall}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", action="store_true", help="also run 3 ladders with 21 robots")
    ap.add_argument(
        "--plan-vs-run",
        action="store_true",
        help="also plan and run every example world (benchmarks/plan_vs_run.py)",
    )
    args = ap.parse_args()
    sizes = planning()
    three = sizes[3]
    with tempfile.TemporaryDirectory() as tmp:
        world = two_rib_carriers(Path(tmp))
    two = planning((3,), world=world, label=" (two rib-carriers a cell)")[3]
    result = {
        "makespan_over_lower_bound": round(three["makespan_s"] / three["lower_bound_s"], 4),
        "makespan_over_lower_bound_two_rib_carriers": round(
            two["makespan_s"] / two["lower_bound_s"], 4
        ),
        "makespan_s": three["makespan_s"],
        "makespan_two_rib_carriers_s": two["makespan_s"],
        "speedup_vs_sequential": round(three["sequential_s"] / three["makespan_s"], 3),
        "plan_seconds_10_ladders": sizes[10]["plan_seconds"],
        "plan_seconds": {str(n): v["plan_seconds"] for n, v in sizes.items()},
        "feasible_plan_seconds": {str(n): v["feasible_plan_seconds"] for n, v in sizes.items()},
    }
    if args.run:
        with tempfile.TemporaryDirectory() as tmp:
            got = run_three(Path(tmp))
        r = got["report"]
        result["lockstep_rtf_21_robots"] = round(r["sim_seconds"] / r["wall_seconds"], 3)
        result["run_ok"] = r["ok"]
        result["run_collisions"] = r["unintended_collisions"]
        result["run_ladders_complete"] = r["ladders_complete"]
        # The floor, side by side: a bare tick/answer loop over as many processes as the
        # run had besides the simulator (the report's count leaves central out).
        answerers = r["processes"] - 1
        floors = [floor_rtf(1000, answerers) for _ in range(3)]
        print(f"floor, {answerers} answering processes: rtf {max(floors):.2f}", flush=True)
        result["processes"] = r["processes"]
        result["floor_rtf_21_robots"] = round(max(floors), 3)
        result["lockstep_over_floor"] = round(
            result["lockstep_rtf_21_robots"] / result["floor_rtf_21_robots"], 3
        )
    if args.plan_vs_run:
        from benchmarks.plan_vs_run import main as plan_vs_run

        result.update(plan_vs_run([]))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
