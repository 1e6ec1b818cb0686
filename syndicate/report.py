"""The run report of the assembly (JSON): what the leader publishes when it is over.

Fields (docs/assembly.md): ``ok``, ``error``, ``sim_seconds``, ``wall_seconds``,
``steps``, ``ribs_installed``, ``rib_errors_mm``/``rib_errors_deg`` (per rib),
``spar_errors_mm``/``spar_errors_deg``, ``unintended_collisions``,
``max_formation_deviation_mm`` (over :data:`FORMATION_TOLERANCE_MM`, the run is not
``ok``), ``max_holder_disagreement_mm``, ``guard`` (what the simulator's guard did to
the commands: clamped, refused by sender, stale stops, the largest over the limits),
``shuffles``,
``collisions`` (each unintended one: the pair, where and when; any makes the run
not ``ok``), ``intersections`` (passages and waits), ``pose_age_ms`` (at the controllers),
``per_step`` (simulated and wall start and end), ``robots`` (the fleet table);
the launcher adds ``processes``, ``seed`` and ``cpu`` (:mod:`syndicate.cpu`).
"""

from __future__ import annotations

import math
from typing import Any

import ipc
from simulator.geometry import wrap
from simulator.messages import TrackingQuery, WorldQuery
from syndicate.frame import describe, to_file
from syndicate.state import LeaderState

WALL_FIELDS = ("wall_seconds", "pose_age_ms", "processes", "cpu")
# A carrying group whose pairwise distances change by more than this has bent what it
# holds: the run is not ok (docs/reliability.md). The hybrid demo's real carrier keeps
# within it; lockstep keeps to 0.000 mm.
FORMATION_TOLERANCE_MM = 5.0


def _guard(state) -> dict:
    """What the simulator's guard did to the commands (simulator.guard)."""
    return {
        "commands_clamped": state.commands_clamped,
        "commands_refused": dict(state.commands_refused),
        "stale_stops": state.stale_stops,
        "max_command_over_limit": state.max_command_over_limit,
        "lateral_dropped": state.lateral_dropped,
    }


def _errors(lead: LeaderState, state, kind: str) -> tuple[dict, dict]:
    """Each part's placement error (mm, deg) against its assembled pose."""
    factory, ladder = lead.world.factory, lead.world.ladder
    mm, deg = {}, {}
    mine = {q.name for q in (*ladder.spars, *ladder.ribs)}
    for p in state.parts:
        if p.kind == kind and p.name in mine:  # a site's other ladders are theirs
            goal = factory.assembled(ladder.part(p.name))
            mm[p.name] = round(math.hypot(p.x - goal.x, p.y - goal.y) * 1000, 6)
            deg[p.name] = round(abs(math.degrees(wrap(p.theta - goal.theta))), 6)
    return mm, deg


def _pose_ages(stats: list[Any]) -> dict:
    """Pose age at the controllers (wall ms from the simulator's stamp to the controller's
    handler; ``wait_p99``: of that, the time in the controller's own process; ``tail``: the
    poses at or past the p99 of the controller with the longest, split into their time in
    the sender, on the bus and in the controller, means)."""
    stats = [s for s in stats if s is not None and s.samples]
    if not stats:
        return {}
    worst = max(stats, key=lambda s: s.pose_age_ms_p99)
    return {
        "samples": sum(s.samples for s in stats),
        "p50": round(max(s.pose_age_ms_p50 for s in stats), 3),
        "p99": round(max(s.pose_age_ms_p99 for s in stats), 3),
        "max": round(max(s.pose_age_ms_max for s in stats), 3),
        "wait_p99": round(max(s.pose_wait_ms_p99 for s in stats), 3),
        # Where the tail's time went, at the controller whose tail is the longest.
        "tail": {
            "sender": round(worst.tail_sender_ms, 3),
            "bus": round(worst.tail_bus_ms, 3),
            "controller": round(worst.tail_controller_ms, 3),
        },
    }


def _real(lead: LeaderState, bus: ipc.Module) -> dict:
    """Each role played by a real robot: when it switched, the jump, and (while it still
    tracks) the clock relation the simulator estimated, with its uncertainty."""
    out = {}
    for robot, role in lead.real.items():
        out[robot] = role.report(lead.origin)
        t = bus.query(TrackingQuery(robot), to="simulator", timeout=10)
        if t.real:
            out[robot].update(
                clock_offset_s=round(t.clock_offset_s, 6),
                clock_rate=round(t.clock_rate, 9),
                clock_sd_ms=round(t.clock_sd_s * 1000, 3),
                odometry_age_ms=round(t.odometry_age_s * 1000, 3),
                stale_steps=t.stale,
            )
    return out


def report(
    lead: LeaderState,
    bus: ipc.Module,
    wall_s: float,
    ok: bool,
    error: str = "",
    controller_stats: list[Any] | None = None,
) -> dict:
    """The run report (see docs/assembly.md for the fields)."""
    state = bus.query(WorldQuery(), to="simulator", timeout=10)
    spar_mm, spar_deg = _errors(lead, state, "spar")
    rib_mm, rib_deg = _errors(lead, state, "rib")
    installed = set(lead.installed)
    f = lead.world.factory
    pairs = []
    for c in lead.collisions:
        x, y = to_file(f, c.x, c.y)  # where the user's factory.json has it
        pairs.append(
            {"a": c.a, "b": c.b, "x_m": round(x, 4), "y_m": round(y, 4), "sim_time_s": c.time}
        )
    if state.collisions and ok:
        # A run that collides is a failed run, whatever its tasks say.
        ok = False
        named = "; ".join(
            f"{p['a']} / {p['b']} at ({p['x_m']:.2f}, {p['y_m']:.2f}) m, {p['sim_time_s']:.2f} s"
            for p in pairs[:3]
        )
        more = f" (and {len(pairs) - 3} more)" if len(pairs) > 3 else ""
        error = f"{state.collisions} unintended collision(s): {named}{more}"
    bent = state.max_formation_deviation * 1000
    if bent > FORMATION_TOLERANCE_MM and ok:
        ok = False
        error = (
            f"a carrying formation bent by {bent:.1f} mm "
            f"(more than the {FORMATION_TOLERANCE_MM:g} mm tolerated)"
        )
    return {
        "ok": ok,
        "error": error,
        "sim_seconds": round(state.time, 6),
        "wall_seconds": round(wall_s, 3),
        "steps": state.step,
        "ribs_installed": len(installed),
        "rib_errors_mm": {k: v for k, v in rib_mm.items() if k in installed},
        "rib_errors_deg": {k: v for k, v in rib_deg.items() if k in installed},
        "spar_errors_mm": spar_mm,
        "spar_errors_deg": spar_deg,
        "unintended_collisions": state.collisions,
        "collisions": pairs,
        "max_formation_deviation_mm": round(state.max_formation_deviation * 1000, 6),
        "max_holder_disagreement_mm": round(state.max_disagreement * 1000, 6),
        "guard": _guard(state),
        "shuffles": lead.shuffles,
        "intersections": lead.traffic.stats() if lead.traffic else {},
        "floor_waits": lead.traffic.floor_waits if lead.traffic else 0,
        **({"real": _real(lead, bus)} if lead.real else {}),
        **({"frame": frame} if (frame := describe(f)) else {}),
        "pose_age_ms": _pose_ages(controller_stats or []),
        "per_step": lead.steps,
        "robots": lead.fleet.table(),
    }


LADDER_FIELDS = (
    "ribs_installed",
    "rib_errors_mm",
    "rib_errors_deg",
    "spar_errors_mm",
    "spar_errors_deg",
    "shuffles",
    "per_step",
)


def site_report(
    states: list[LeaderState],
    bus: ipc.Module,
    wall_s: float,
    ok: bool,
    error: str = "",
    controller_stats: list[Any] | None = None,
    account: dict | None = None,
) -> dict:
    """The run report of a site: the whole run's figures (as :func:`report`'s), each
    ladder's own under ``ladders`` (by station), and, when the planner ran it, its
    account under ``plan`` with the makespan, each robot's utilization and the re-plans.
    A ladder is complete when all its ribs are in; the run is ok when every ladder is."""
    whole = report(states[0], bus, wall_s, ok, error, controller_stats)
    ladders = {}
    for st in states:
        one = report(st, bus, wall_s, ok, error)
        ladder = {k: one[k] for k in LADDER_FIELDS}
        ladder["complete"] = one["ribs_installed"] == len(st.world.ladder.ribs)
        ends = [s["sim_end"] for s in st.steps if "sim_end" in s]
        ladder["sim_seconds"] = round(max(ends, default=0.0), 6)
        ladders[st.station] = ladder
    for k in LADDER_FIELDS:
        whole.pop(k, None)
    whole["ribs_installed"] = sum(v["ribs_installed"] for v in ladders.values())
    whole["shuffles"] = sum(v["shuffles"] for v in ladders.values())
    whole["ladders"] = ladders
    whole["ladders_complete"] = sum(v["complete"] for v in ladders.values())
    whole["makespan_s"] = max((v["sim_seconds"] for v in ladders.values()), default=0.0)
    whole["per_step"] = [s for st in states for s in st.steps]
    if whole["ok"] and whole["ladders_complete"] < len(ladders):
        whole["ok"] = False
        short = [n for n, v in ladders.items() if not v["complete"]]
        whole["error"] = whole["error"] or f"not complete: {', '.join(short)}"
    if account is not None:
        whole["plan"] = account
        whole["utilization"] = account["utilization"]
        whole["replans"] = account["replans"]
    return whole


def comparable(report: dict) -> dict:
    """The report without what depends on the wall clock or the placement: two lockstep
    runs of the same assembly give the same comparable report."""
    r = {k: v for k, v in report.items() if k not in WALL_FIELDS}
    r["per_step"] = _unwalled(report["per_step"])
    if "ladders" in report:  # a site's: each ladder's steps too
        r["ladders"] = {
            name: {**ladder, "per_step": _unwalled(ladder.get("per_step", []))}
            for name, ladder in report["ladders"].items()
        }
    if "plan" in report:  # the planner's: what its solver took of the wall clock
        plan = {k: v for k, v in report["plan"].items() if k != "plan_seconds"}
        plan["improvements"] = [
            {k: v for k, v in i.items() if k != "plan_seconds"}
            for i in report["plan"].get("improvements", [])
        ]
        r["plan"] = plan
    return r


def _unwalled(steps: list[dict]) -> list[dict]:
    return [{k: v for k, v in s.items() if not k.startswith("wall")} for s in steps]
