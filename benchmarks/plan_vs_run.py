"""The plan against the run: each example world planned and run in lockstep (one process,
two runs at a time), its planned makespan against the run's.

Beside each run, in the same process and from the same world: the makespan planned with
the default world's measured durations as they are (what the planner used before each
floor moved them, ``make_problem(..., floor=False)``). Both errors are against the same
run.

Run: ``python benchmarks/plan_vs_run.py [--worlds NAME ...]`` (or ``benchmarks/planner.py
--plan-vs-run``). Last line: a JSON object with ``plan_vs_run_error`` (the mean over the
worlds and the mixed site of |run - planned| / planned), ``plan_vs_run_error_max``, the
same two with the measured durations as they are (``..._measured_only``),
``plan_vs_run_error_mixed_site`` (three cells of different ladders and crews on one
floor: the default, seven-ribs, short-close), and each world's figures.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from syndicate.planner import make_problem, plan  # noqa: E402
from syndicate.site import load_site  # noqa: E402

WORLDS = ROOT / "examples" / "worlds"
DEFAULT_WORLDS = [
    "three-ribs",
    "seven-ribs",
    "long-spars",
    "more-carriers",
    "short-close",
    "mirrored",
    "lot-far-side",
    "turned",
    "corner",
    "pillars",
    "narrow-link",
]


# A site of three cells of different ladders and crews, side by side on one floor.
MIXED = "mixed-site"
MIXED_CELLS = [None, "seven-ribs", "short-close"]


def mixed_site(tmp: Path) -> Path:
    """The folder of :data:`MIXED`'s ``site.json`` (syndicate/site.py)."""
    folder = tmp / MIXED
    folder.mkdir()
    cells = [
        {"world": None if w is None else str(WORLDS / w), "offset_m": [22 * i, 0]}
        for i, w in enumerate(MIXED_CELLS)
    ]
    doc = {"description": "three cells: the default, seven-ribs, short-close", "cells": cells}
    (folder / "site.json").write_text(json.dumps(doc))
    return folder


def folder_of(name: str, tmp: Path) -> Path:
    return tmp / MIXED if name == MIXED else WORLDS / name


def planned_measured_only(name: str, tmp: Path) -> float:
    """The makespan planned for world ``name`` with the measured durations as they are."""
    site = load_site(folder_of(name, tmp))
    return plan(make_problem(site, floor=False)).makespan


def run_all(names: list[str], tmp: Path, at_once: int = 2) -> dict[str, dict]:
    """Each world's planned lockstep run, ``at_once`` at a time: its report."""
    pending, running, done = list(names), {}, {}
    while pending or running:
        while pending and len(running) < at_once:
            name = pending.pop(0)
            cpu = str(min({0, 1} - {c for _, c in running.values()}, default=0))
            report = tmp / f"{name}.json"
            world = str(folder_of(name, tmp))
            cmd = [sys.executable, "-m", "syndicate.cli", "demo", "--world", world]
            cmd += ["--planner", "--placement", "one", "--cpu", cpu, "--report", str(report)]
            p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            running[name] = (p, int(cpu))
        for name, (p, _) in list(running.items()):
            if p.poll() is None:
                continue
            err = p.stderr.read().decode(errors="replace") if p.stderr else ""
            report = tmp / f"{name}.json"
            done[name] = json.loads(report.read_text()) if report.exists() else {"error": err}
            del running[name]
            print(f"{name}: exit {p.returncode}", flush=True)
        time.sleep(0.5)
    return done


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", nargs="+", default=[*DEFAULT_WORLDS, MIXED])
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        mixed_site(tmp)
        reports = run_all(args.worlds, tmp)
        rows = compare(args.worlds, reports, tmp)
    errors = [v["error"] for v in rows.values()]
    before = [v["error_measured_only"] for v in rows.values()]
    return {
        "plan_vs_run_error": round(sum(errors) / len(errors), 4) if errors else None,
        "plan_vs_run_error_max": max(errors, default=None),
        "plan_vs_run_error_measured_only": round(sum(before) / len(before), 4) if before else None,
        "plan_vs_run_error_max_measured_only": max(before, default=None),
        "plan_vs_run_error_mixed_site": rows.get(MIXED, {}).get("error"),
        "worlds_run": len(rows),
        "worlds": rows,
    }


def compare(names: list[str], reports: dict[str, dict], tmp: Path) -> dict[str, dict]:
    """Each run's makespan against its plan and against the measured-only plan."""
    rows = {}
    for name in names:
        r = reports[name]
        if not r.get("ok"):
            print(f"{name}: the run failed: {r.get('error')}", flush=True)
            continue
        run, planned = r["makespan_s"], r["plan"]["planned_makespan_s"]
        measured = planned_measured_only(name, tmp)
        rows[name] = {
            "run_s": round(run, 1),
            "planned_s": round(planned, 1),
            "error": round(abs(run - planned) / planned, 4),
            "planned_measured_only_s": round(measured, 1),
            "error_measured_only": round(abs(run - measured) / measured, 4),
            "collisions": r["unintended_collisions"],
        }
        row = rows[name]
        print(
            f"{name:14s} run {run:7.1f} s  planned {planned:7.1f} s ({row['error']:6.1%})  "
            f"measured durations only {measured:7.1f} s ({row['error_measured_only']:6.1%})",
            flush=True,
        )
    return rows


if __name__ == "__main__":
    print(json.dumps(main()))
