"""The syndicate command line: the demo runs and reports; bad options get a clear error."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.conftest import ROOT


def syndicate(
    *args: str, timeout: float = 120, module: str = "syndicate.cli"
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_bus_demo_runs_across_processes_and_saves_its_report(tmp_path) -> None:
    report = tmp_path / "report.json"
    r = syndicate("bus-demo", "--seconds", "1", "--robots", "2", "--report", str(report))
    assert r.returncode == 0, r.stdout + r.stderr
    data = json.loads(report.read_text())
    print(data)
    assert data["robots"] == 2 and data["processes"] == 4  # central, two robots, the leader
    assert data["poses_handled"] > 0 and data["queries"] > 0
    assert 0 < data["poses_handled"] <= data["poses_sent"]


def test_bad_options_name_the_option() -> None:
    r = syndicate("demo", "--pose-rate", "0")
    assert r.returncode == 2 and "--pose-rate must be > 0, got '0'" in r.stderr
    r = syndicate("demo", "--placement", "everywhere")
    assert r.returncode == 2 and "argument --placement: invalid choice: 'everywhere'" in r.stderr
    r = syndicate("demo", "--record", "run.log")
    assert r.returncode == 2 and "--record: 'run.log' must end in .mcap" in r.stderr
    r = syndicate("demo", "--seed", "-1")
    assert r.returncode == 2 and "--seed must be >= 0, got '-1'" in r.stderr
    r = syndicate("demo", "--control-fifo", "100")
    assert r.returncode == 2 and "--control-fifo must be <= 99, got '100'" in r.stderr
    r = syndicate("run", "tree.py", "--cpu", "all")
    assert r.returncode == 2
    assert "argument --cpu: expected auto, none or a CPU's index (0, 1, ...), got 'all'" in r.stderr
    r = syndicate("bus-demo", "--robots", "many")
    assert r.returncode == 2 and "--robots must be a number, got 'many'" in r.stderr


def test_python_m_syndicate_and_its_version() -> None:
    from syndicate import __version__

    r = syndicate("--version", module="syndicate")
    assert r.returncode == 0 and r.stdout.strip() == f"syndicate {__version__}"


def test_real_roles_are_checked_before_anything_starts() -> None:
    r = syndicate("demo", "--real", "rib-catcher-1")
    assert r.returncode == 2 and "expected ROBOT=REAL or ROBOT=REAL@STEP" in r.stderr
    r = syndicate("demo", "--real", "rib-catcher-1=realbot-1@lunch")
    assert r.returncode == 2 and "'lunch' is not a step (one of: spar retrieval" in r.stderr
    r = syndicate("demo", "--real", "rib-catcher-1=realbot-1", "--real-frame", "1,2")
    assert r.returncode != 0 and "--real-frame: expected X,Y,DEG, got '1,2'" in r.stderr
    r = syndicate("demo", "--real", "nobody-1=realbot-1")
    assert r.returncode == 2 and "no robot 'nobody-1' in the roster" in r.stderr
    assert "starting" not in r.stdout


def test_keys_are_made_once_each_in_a_private_folder(tmp_path) -> None:
    keys = tmp_path / "keys"
    cmd = [sys.executable, "-m", "syndicate.cli", "keys", str(keys), "leader", "c1"]
    first = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert first.returncode == 0 and "3 new key pair(s)" in first.stdout
    assert sorted(p.name for p in keys.iterdir()) == [
        "c1.key",
        "c1.key_secret",
        "central.key",
        "central.key_secret",
        "leader.key",
        "leader.key_secret",
    ]
    assert keys.stat().st_mode & 0o777 == 0o700
    before = (keys / "leader.key_secret").read_text()
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert "0 new key pair(s)" in again.stdout  # an existing key is never replaced
    assert (keys / "leader.key_secret").read_text() == before
    bad = subprocess.run([*cmd[:-2], "../x"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert bad.returncode == 2 and "cannot name a key" in bad.stderr
