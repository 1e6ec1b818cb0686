"""The planner on mixed sites: seeded sites of 3, 10 and 30 cells side by side, each cell
with a crew of its own, every step's duration perturbed by the seed, and two breakdowns.

- Crews: spar-carriers 5 to 8 and rib-carriers 1 to 3 a cell, by the seed.
- Lending: each site is planned twice, side by side, a rib's carrier from its own cell (as
  runs are planned) or also from the nearest cell with more rib-carriers
  (``cross_cell_gain``: the makespan with lending over without, the mean over the sites;
  ``cross_cell_gain_best``, the least).
- Neighbouring cells share the link corridor between them (:func:`syndicate.site.place_cells`).
- Durations: each measured one times a factor from 0.8 to 1.2, by the seed.
- Breakdowns: at a third and at two thirds of the plan, a robot at work then is lost; what is
  left is re-planned by the solver (:mod:`syndicate.planner.replan`), timed, and checked.

Run: ``python benchmarks/mixed_sites.py [--seeds N]``. Last line: a JSON object with
``gap_to_proven_bound_30_cells`` (CP-SAT's relative gap to its proven bound, on every core
within a 10 s wall limit), ``plan_seconds_30_cells``, ``replan_seconds_p95_10_cells``,
``replans_valid`` (every re-plan passes the checker), ``waiting_reduction`` (waiting holding
parts after the just-in-time pass over before, mean over the sites), ``cross_cell_gain``,
``cross_cell_gain_best`` and ``sites_with_lending``.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from syndicate.planner import load_durations, make_problem, plan  # noqa: E402
from syndicate.planner.replan import remaining, replan  # noqa: E402
from syndicate.planner.validity import problems, unstaffed  # noqa: E402
from syndicate.site import cell_pitch, place_cells  # noqa: E402
from syndicate.world import load_world  # noqa: E402

SIZES = (3, 10, 30)
WALL_S = 10.0


def crew_world(tmp: Path, spar: int, rib: int):
    """The default world with ``spar`` spar-carriers and ``rib`` rib-carriers."""
    folder = tmp / f"crew-{spar}-{rib}"
    if not folder.exists():
        folder.mkdir()
        roster = json.loads((ROOT / "syndicate" / "data" / "roster.json").read_text())
        counts = {"spar-carrier": spar, "rib-carrier": rib}
        for entry in roster["robots"]:
            entry["count"] = counts.get(entry["kind"], entry["count"])
        (folder / "roster.json").write_text(json.dumps(roster))
    return load_world(directory=folder)


def mixed_site(cells: int, seed: int, tmp: Path):
    """A site of ``cells`` cells, each its own crew, by ``seed``."""
    rng = random.Random(seed)
    worlds = [crew_world(tmp, rng.randint(5, 8), rng.randint(1, 3)) for _ in range(cells)]
    pitch = cell_pitch(load_world())
    return place_cells([(w, (i * pitch, 0.0)) for i, w in enumerate(worlds)])


def perturbed(seed: int) -> dict:
    """The measured durations, each times a factor in [0.8, 1.2] by ``seed``."""
    rng = random.Random(seed * 7919)
    out = {}
    for kind, value in load_durations().items():
        if kind == "speed":
            out[kind] = value
            continue
        default, measured = value
        out[kind] = (
            default * rng.uniform(0.8, 1.2),
            {part: s * rng.uniform(0.8, 1.2) for part, s in measured.items()},
        )
    return out


def breakdowns(problem, p, rng: random.Random) -> list[tuple[float, str]]:
    """Two losses: at a third and two thirds of the plan, a robot at work then."""
    out = []
    for f in (1 / 3, 2 / 3):
        t = p.makespan * f
        busy = sorted(
            {
                r
                for s, begin in p.start.items()
                if begin <= t < p.end[s]
                for r in p.robots_of(s, problem)
            }
        )
        if busy:
            out.append((t, rng.choice(busy)))
    return out


def lent(problem, p) -> int:
    """How many rib-carrier roles a robot of another cell took."""
    return sum(
        1
        for rid, team in p.assign.items()
        if problem.roles[rid].name == "carrier"
        and any(problem.robots[n].station != problem.roles[rid].ladder for n in team)
    )


def one_site(cells: int, seed: int, tmp: Path) -> dict:
    site = mixed_site(cells, seed, tmp)
    problem = make_problem(site, durations=perturbed(seed))
    short = unstaffed(problem)
    if short:
        return {"refused": short}
    t0 = time.monotonic()
    p = plan(problem, budget_s=WALL_S, workers=0, wall_s=WALL_S)
    seconds = time.monotonic() - t0
    # The same site with a rib's carrier lent from the next cell where it has more of them
    # (not what runs are planned with: docs/planning.md), side by side.
    lending = plan(problem, budget_s=WALL_S, workers=0, wall_s=WALL_S, lend=True)
    row = {
        "cells": cells,
        "seed": seed,
        "makespan_s": round(p.makespan, 1),
        "makespan_with_lending_s": round(lending.makespan, 1),
        "lent": lent(problem, lending),
        "plan_seconds": round(seconds, 2),
        "gap": p.gap,
        "valid": problems(problem, p) == [],
        "waiting_s": p.waiting_s,
        "replans": [],
    }
    rng = random.Random(seed)
    lost: set[str] = set()
    for now, robot in breakdowns(problem, p, rng):
        lost.add(robot)
        began = {s: b for s, b in p.start.items() if b <= now}
        ended = {s for s in began if p.end[s] <= now}
        left, _ = remaining(problem, p, now, began, ended, set(), lost)
        t0 = time.monotonic()
        new = replan(left)
        took = time.monotonic() - t0
        row["replans"].append(
            {
                "at_s": round(now, 1),
                "lost": robot,
                "seconds": round(took, 3),
                "solver": new.solver,
                "makespan_s": round(new.makespan, 1),
                "valid": problems(left, new) == [],
                "dropped": len(new.dropped),
            }
        )
    return row


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="sites of each size (default 3)")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="cells a site")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for cells in args.sizes:
            for seed in range(1, args.seeds + 1):
                row = one_site(cells, seed, Path(folder))
                rows.append(row)
                replans = [(r["seconds"], r["solver"], r["valid"]) for r in row.get("replans", [])]
                print(
                    f"{cells:3d} cells, seed {seed}: makespan {row.get('makespan_s')} s, "
                    f"planned in {row.get('plan_seconds')} s, gap {row.get('gap')}, "
                    f"{row.get('makespan_with_lending_s')} s with lending "
                    f"({row.get('lent')} roles lent), "
                    f"re-plans {replans}",
                    flush=True,
                )

    def of(cells: int, key: str) -> list:
        return [r[key] for r in rows if r.get("cells") == cells and r.get(key) is not None]

    replan_10 = sorted(x["seconds"] for r in rows if r.get("cells") == 10 for x in r["replans"])
    p95 = replan_10[min(len(replan_10) - 1, int(0.95 * len(replan_10)))] if replan_10 else None
    waits = [r["waiting_s"] for r in rows if r.get("waiting_s") and r["waiting_s"][0]]
    reductions = [after / before for before, after in waits]
    # The makespan with lending over without, each site's (1.0: no gain).
    gains = [r["makespan_with_lending_s"] / r["makespan_s"] for r in rows if "lent" in r]
    return {
        "gap_to_proven_bound_30_cells": max(of(30, "gap"), default=None),
        "plan_seconds_30_cells": max(of(30, "plan_seconds"), default=None),
        # Sites whose plan is greedy's: CP-SAT found none within the limit (no gap at all,
        # so not in the gap's maximum above).
        "greedy_only_30_cells": sum(1 for r in rows if r.get("cells") == 30 and r["gap"] is None),
        "replan_seconds_p95_10_cells": p95,
        "replans_valid": all(x["valid"] for r in rows for x in r.get("replans", [])),
        "replans_by_solver": sum(
            1 for r in rows for x in r.get("replans", []) if x["solver"] == "cp-sat"
        ),
        "replans": sum(len(r.get("replans", [])) for r in rows),
        "plans_valid": all(r.get("valid", False) for r in rows),
        "waiting_reduction": round(statistics.mean(reductions), 4) if reductions else None,
        "cross_cell_gain": round(statistics.mean(gains), 4) if gains else None,
        "cross_cell_gain_best": round(min(gains), 4) if gains else None,
        "sites_with_lending": sum(1 for r in rows if r.get("lent")),
        "sites": rows,
    }


if __name__ == "__main__":
    print(json.dumps(main()))
