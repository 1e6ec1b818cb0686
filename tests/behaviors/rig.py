"""A lockstep rig for the tests: central, simulator, controllers and behaviors as processes.

The test process is one more module (``test.exec``) running a TDL executive on
the simulated clock; the simulator starts stepping once every component and
the test have said they are ready, so a run is deterministic.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import ipc
from simulator import messages as S
from simulator.process import wait_ready
from tdl import Executive

TEST_MODULE = "test.exec"


class Rig:
    def __init__(
        self,
        procs: Any,
        sock_dir: Path,
        scenario: dict,
        placement: str = "separate",
        mode: str = "lockstep",
    ) -> None:
        self.procs, self.dir, self.mode = procs, sock_dir, mode
        self.address = f"ipc://{sock_dir}/central"
        self.scenario_file = sock_dir / "scenario.json"
        self.scenario_file.write_text(json.dumps(scenario))
        env = {"SYNDICATE_CENTRAL": self.address}
        central = procs.start("-m", "ipc.central", "--address", self.address)
        assert central.stdout.readline().startswith("central: listening"), central.stderr.read()
        names = [r["name"] for r in scenario["robots"]]
        components = [f"{n}.{part}" for n in names for part in ("controller", "behaviors")]
        sc = str(self.scenario_file)
        if placement == "separate":
            for n in names:
                procs.start(
                    "-m",
                    "behaviors.controller",
                    "--scenario",
                    sc,
                    "--robot",
                    n,
                    "--mode",
                    mode,
                    env=env,
                )
                procs.start(
                    "-m",
                    "behaviors.blocks",
                    "--scenario",
                    sc,
                    "--robot",
                    n,
                    "--mode",
                    mode,
                    env=env,
                )
        elif placement == "per-robot":
            for n in names:
                procs.start(
                    "-m", "behaviors.robot", "--scenario", sc, "--robot", n, "--mode", mode, env=env
                )
        elif placement == "one":
            robots = [a for n in names for a in ("--robot", n)]
            procs.start("-m", "behaviors.robot", "--scenario", sc, *robots, "--mode", mode, env=env)
        else:
            raise ValueError(placement)
        wait_for = ",".join([*components, TEST_MODULE])
        self.sim = procs.start(
            "-m", "simulator", "--scenario", sc, "--mode", mode, "--wait-for", wait_for, env=env
        )
        clock = ipc.SimClock() if mode == "lockstep" else None
        self.bus = ipc.Module(TEST_MODULE, self.address, clock=clock)
        self.executive = Executive(self.bus)
        self.poses: list[S.Poses] = []
        self.collisions: list[S.CollisionEvent] = []
        self.contacts: list[S.ContactEvent] = []
        self.bus.subscribe(S.Poses, lambda m, e: self.poses.append(m))
        self.bus.subscribe(S.CollisionEvent, lambda m, e: self.collisions.append(m))
        self.bus.subscribe(S.ContactEvent, lambda m, e: self.contacts.append(m))
        wait_ready(self.bus, {*components, "simulator"}, timeout=30)

    def start(self) -> None:
        """Say the test is ready: the simulator starts stepping."""
        self.executive.step(0)
        S.answer_ready(self.bus)

    def run(self, call: Any, timeout: float = 120.0) -> Any:
        """Spawn ``call``, start the clock, run it to completion; returns the root node."""
        root = self.executive.spawn(call)
        self.start()
        self.executive.run_until(lambda: root.done, timeout=timeout)
        self.executive.raise_failure(root)
        return root

    def world(self) -> S.WorldState:
        return self.bus.query(S.WorldQuery(), to="simulator", timeout=10)

    def close(self) -> None:
        try:
            if self.bus.is_connected("simulator"):
                self.bus.query(S.StopRequest(), to="simulator", timeout=5)
            end = time.monotonic() + 5
            while self.sim.poll() is None and time.monotonic() < end:
                self.bus.listen(0.05)
        finally:
            self.bus.close()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def robot(name: str, kind: str, x: float, y: float, theta_deg: float = 0.0) -> dict:
    return {"name": name, "kind": kind, "pose": {"x_m": x, "y_m": y, "theta_deg": theta_deg}}


def spar(name: str, x: float, y: float, length: float = 2.0, theta_deg: float = 0.0) -> dict:
    return {
        "name": name,
        "kind": "spar",
        "shapes": [{"box": {"center_m": [0, 0], "size_m": [length, 0.1]}}],
        "pose": {"x_m": x, "y_m": y, "theta_deg": theta_deg},
    }
