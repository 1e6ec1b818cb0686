"""The world on its own (no bus): exact integration, holders, disagreement, layers."""

from __future__ import annotations

import math

import pytest

from simulator import Pose, World, integrate, parse_scenario, twist_to


def world(robots, parts=()) -> World:
    return World(parse_scenario({"robots": list(robots), "parts": list(parts)}))


def r(name, kind, x, y, th=0.0):
    return {"name": name, "kind": kind, "pose": {"x_m": x, "y_m": y, "theta_deg": th}}


def box(name, x, y, w, h, kind="spar"):
    return {
        "name": name,
        "kind": kind,
        "pose": {"x_m": x, "y_m": y},
        "shapes": [{"box": {"center_m": [0, 0], "size_m": [w, h]}}],
    }


def test_a_constant_twist_moves_on_the_exact_arc() -> None:
    w = world([r("a", "rib-carrier", 1.0, 0.0, 90.0)])
    # About the origin at 0.5 rad/s: body twist (v, 0, w) with v = w * r, r = 1.
    w.command("a", 0.5, 0.0, 0.5)
    for _ in range(100):
        w.advance(0.02)
    p = w.robots["a"].pose
    assert math.hypot(p.x, p.y) == pytest.approx(1.0, abs=1e-12)
    assert math.atan2(p.y, p.x) == pytest.approx(1.0, abs=1e-12)
    # ...and twist_to is its exact inverse
    a, b = Pose(0.3, -0.2, 1.0), Pose(-1.0, 2.0, -2.5)
    q = integrate(a, *twist_to(a, b, 0.7), 0.7)
    assert abs(q.x - b.x) < 1e-12 and abs(q.y - b.y) < 1e-12


def test_a_heading_stays_in_minus_pi_to_pi_after_turning_past_a_full_circle() -> None:
    w = world([r("a", "rib-carrier", 0.0, 0.0, 170.0)])
    w.command("a", 0.0, 0.0, 0.5)
    steps = 700  # 14 s at 0.5 rad/s: 7 rad, more than a full turn
    for _ in range(steps):
        w.advance(0.02)
    theta = w.robots["a"].pose.theta
    turned = math.radians(170.0) + 0.5 * 0.02 * steps
    assert -math.pi < theta <= math.pi
    assert math.remainder(theta - turned, math.tau) == pytest.approx(0.0, abs=1e-9)


def test_several_holders_and_their_disagreement_is_measured() -> None:
    w = world(
        [r("c1", "spar-carrier", -0.6, -0.39, 90.0), r("c2", "spar-carrier", 0.6, -0.39, 90.0)],
        [box("spar", 0, 0, 2.0, 0.1)],
    )
    assert w.grab("c1", "spar")[0] and w.grab("c2", "spar")[0]
    assert set(w.parts["spar"].holders) == {"c1", "c2"}
    w.command("c1", 0.0, 0.0, 0.0)
    w.command("c2", 0.1, 0.0, 0.0)  # pulls ahead: 1 cm over 0.1 s
    for _ in range(5):
        w.advance(0.02)
    part = w.parts["spar"]
    assert part.disagreement == pytest.approx(0.01, abs=1e-9)
    assert w.max_disagreement() == part.max_disagreement
    assert w.release("c1") == ["spar"] and list(part.holders) == ["c2"]


def test_held_parts_do_not_collide_with_their_holders_but_bases_collide() -> None:
    w = world(
        [r("c1", "spar-carrier", -0.6, -0.39, 90.0), r("b", "spar-carrier", 3.0, -0.39, 90.0)],
        [box("spar", 0, 0, 2.0, 0.1)],
    )
    assert w.grab("c1", "spar")[0]
    w.command("b", 0.0, 1.0, 0.0)  # body +y is world -x: b drives sideways toward c1
    hits = []
    for _ in range(200):
        hits += w.advance(0.02)[0]
    print(hits)
    pairs = {(c.a, c.b) for c in hits}
    assert ("b", "spar") in pairs  # b's raised gripper meets the held spar first
    assert ("b", "c1") in pairs  # then the bases
    assert ("c1", "spar") not in pairs  # a holder never collides with what it holds


def test_overlaps_asked_only_near_what_moved_are_those_of_asking_everything() -> None:
    """The world re-asks pymunk only about shapes that moved or changed layer and those
    near them; a twin whose every shape is asked every step sees the same events, with the
    same points, while robots wander, stand still, grab, lift and bump into idle ones."""
    import random

    def build() -> World:
        return world(
            [
                r("c1", "spar-carrier", -0.6, -0.39, 90.0),
                r("c2", "spar-carrier", 0.6, -0.39, 90.0),
                r("rc", "rib-carrier", 0.0, 1.2),
                r("idle", "spar-carrier", 1.6, 1.0),
                r("bump", "rib-carrier", 1.6, 2.6),  # drives into idle
                r("cat", "rib-catcher", -1.8, 1.0),
            ],
            [box("spar", 0, 0, 2.0, 0.1), box("rib", 0.0, -1.2, 0.1, 0.8, kind="rib")],
        )

    cached, fresh = build(), build()
    rng = random.Random(7)
    events = 0
    for w in (cached, fresh):
        w.command("bump", 0.0, -0.2, 0.0)
    for step in range(3000):
        if step % 50 == 0:  # a new twist for some robots, the others stop
            for name in ("c1", "c2", "rc", "cat"):
                twist = (0.0, 0.0, 0.0)
                if rng.random() < 0.6:
                    twist = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-1, 1))
                cached.command(name, *twist)
                fresh.command(name, *twist)
        if step == 300:
            for w in (cached, fresh):
                w.grab("c1", "spar")
                w.set_lift("rc", False)
        if step == 900:
            for w in (cached, fresh):
                w.release("c1")
                w.set_lift("rc", True)
        fresh._hits.clear()  # every shape asked again, as before the cache
        got, want = cached.advance(0.02), fresh.advance(0.02)
        assert got == want, step
        assert cached._touching == fresh._touching, step
        events += len(got[0]) + len(got[1])
    assert events >= 5  # the wandering did meet things
    assert any("idle" in (c.a, c.b) for c in cached.collisions)


def test_an_obstacle_is_hit_by_bases_and_carried_parts() -> None:
    """A pillar of the floor: a base driven into it, and a part carried into it, each a
    collision naming the pillar."""
    doc = {
        "robots": [r("a", "spar-carrier", 0, 3), r("c1", "spar-carrier", -0.6, -0.39, 90.0)],
        "parts": [box("spar", 0, 0, 2.0, 0.1)],
        "obstacles": [
            {"name": "pillar", "polygon_m": [[0.6, 2.9], [0.8, 2.9], [0.8, 3.1], [0.6, 3.1]]},
            {"name": "rack", "polygon_m": [[1.5, -0.1], [1.5, 0.1], [1.7, 0.1], [1.7, -0.1]]},
        ],
    }
    w = World(parse_scenario(doc))
    assert w.collisions == []
    assert w.grab("c1", "spar")[0]
    w.command("a", 0.3, 0.0, 0.0)
    w.command("c1", 0.0, -0.3, 0.0)  # body -y is world +x: carries the spar toward the rack
    for _ in range(100):
        w.advance(0.02)
    pairs = [(c.a, c.b) for c in w.collisions]
    assert ("a", "pillar") in pairs and ("rack", "spar") in pairs
    hit = next(c for c in w.collisions if c.b == "pillar")
    assert hit.x == pytest.approx(0.6, abs=0.01)
