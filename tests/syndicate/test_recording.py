"""A run's recording loses nothing or says so: complete and readable the moment the command
returns, covering the whole simulated time; a recording that fails (a full disk) fails the
run, with the reason on stderr, and what was written stays readable."""

from __future__ import annotations

import contextlib
import json
import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader

from ipc.mcap import RECORDING_METADATA, read_mcap
from tests.syndicate.test_run import TREE, run


@pytest.mark.timeout(300)
def test_a_one_process_run_recorded_is_complete_when_the_command_returns(tmp_path) -> None:
    record, report = tmp_path / "run.mcap", tmp_path / "report.json"
    code, out, _ = run(
        str(TREE), "--placement", "one", "--record", str(record), "--report", str(report)
    )
    # At once, before anything else could finish it: the summary and footer are written.
    with record.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        said = {m.name: m.metadata for m in reader.iter_metadata()}
    assert code == 0
    assert summary is not None and summary.statistics is not None
    data = json.loads(report.read_text())
    rec = data["recording"]
    st = summary.statistics
    print(rec, st.message_count)
    assert rec["complete"] and rec["dropped"] == 0 and rec["error"] == ""
    assert rec["messages"] == st.message_count > 1000
    # Its log times are the simulated time (lockstep): first to last message, the whole run.
    assert (st.message_end_time - st.message_start_time) / 1e9 >= 0.999 * data["sim_seconds"]
    assert rec["coverage"] >= 0.999
    # The file itself says what it holds, and that nothing was dropped.
    assert said[RECORDING_METADATA] == {"messages": str(st.message_count), "dropped": "0"}
    assert f"recorded {rec['messages']} messages in {record}" in out


@contextlib.contextmanager
def small_disk(kib: int) -> Iterator[Path]:
    """A tmpfs of ``kib`` KiB, mounted for the test (root only: skipped otherwise)."""
    where = Path("/tmp") / f"syn-disk-{uuid.uuid4().hex[:8]}"
    where.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs", str(where)],
        capture_output=True,
        text=True,
    )
    try:
        if mounted.returncode != 0:
            pytest.skip(f"cannot mount a small disk here: {mounted.stderr.strip()}")
        yield where
    finally:
        if mounted.returncode == 0:
            subprocess.run(["umount", str(where)], check=False)
        where.rmdir()


@pytest.mark.timeout(300)
def test_a_disk_that_fills_mid_recording_fails_the_run_and_what_was_written_is_readable(
    tmp_path,
) -> None:
    report = tmp_path / "report.json"
    with small_disk(300) as disk:  # the run records about 800 KB
        record = disk / "run.mcap"
        code, _, err = run(
            str(TREE), "--placement", "one", "--record", str(record), "--report", str(report)
        )
        cut: list[tuple[int, str]] = []
        records = list(read_mcap(record, on_truncated=lambda n, why: cut.append((n, why))))
    data = json.loads(report.read_text())
    rec = data["recording"]
    print(rec, len(records), cut)
    assert code == 1 and not data["ok"]
    assert "No space left on device" in err and "No space left on device" in data["error"]
    assert not rec["complete"] and rec["dropped"] > 0
    # Up to the failure: the records the full disk took, in order, from the run's start.
    assert len(records) == rec["messages"] > 1000 and cut
    assert records[0].log_time == 0.0 and 0 < records[-1].log_time < data["sim_seconds"]
