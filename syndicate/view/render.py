"""``syndicate render run.mcap``: pictures of a recorded run, without a display.

Writes into the output folder:

- ``snapshot-NN.png``: the floor at evenly spaced moments (and the end);
- ``run.gif``: the run animated (``run.mp4`` instead with ``--mp4`` where
  matplotlib finds ffmpeg);
- ``gantt.png``: a timeline of each robot's behaviors (from the behavior
  requests and their answers) under the assembly's steps;
- ``trajectories.png``: every robot's path over the floor.

Times are simulated seconds where the recording has them (lockstep or
realtime, from the messages' headers), else seconds since the first record.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display needed

from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ipc.mcap import McapRecord, read_mcap
from simulator.model import load_kinds
from syndicate.view.draw import draw, draw_regions, extent, new_figure, regions_of, robot_colours
from syndicate.view.scene import Scene
from syndicate.world import Factory, load_factory

BEHAVIOR_COLOURS = {
    "move_to": "#1f77b4",
    "translate": "#17becf",
    "rotate": "#9467bd",
    "rotate_about": "#e377c2",
    "follow": "#ff7f0e",
    "grab": "#2ca02c",
    "release": "#8c564b",
    "lift": "#bcbd22",
    "move_until_contact": "#d62728",
    "hold": "#7f7f7f",
}


def _say_truncated(count: int, why: str) -> None:
    print(f"syndicate: the recording is truncated ({why}); {count} messages recovered")


def timed(records: Iterable[McapRecord]) -> list[tuple[float, McapRecord]]:
    """Each record with its time: the sender's simulated time, else wall seconds since
    the first record (a wall-clocked sender's records get the latest simulated time)."""
    out, first, last_sim = [], None, None
    for r in records:
        if first is None:
            first = r.log_time
        sim = r.sim_time
        if sim is not None:
            last_sim = sim
        t = sim if sim is not None else (last_sim if last_sim is not None else r.log_time - first)
        out.append((t, r))
    return out


def render(
    recording: str | Path,
    out_dir: str | Path,
    snapshots: int = 6,
    frame_every: float = 5.0,
    mp4: bool = False,
    factory: Factory | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Render a recording; returns what was written (paths) and what was seen (counts).

    Raises:
        ValueError: the file is not an MCAP recording, or holds no poses; or ``mp4`` was
            asked for and matplotlib finds no ffmpeg (said before any work is done).
    """
    if mp4 and not FFMpegWriter.isAvailable():
        raise ValueError(
            "--mp4: ffmpeg is not installed (apt-get install ffmpeg); without it, "
            "leave --mp4 out for a GIF"
        )
    say = progress or (lambda text: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records = timed(read_mcap(recording, on_truncated=_say_truncated))
    poses = [t for t, r in records if r.topic == "sim.Poses"]
    if not poses:
        raise ValueError(f"{recording}: no sim.Poses in the recording: nothing to draw")
    start, end = poses[0], poses[-1]
    kinds = load_kinds()
    say(f"{len(records)} records, {start:.1f} to {end:.1f} s")

    # One pass: the scene at every frame time (snapshots are frames too).
    frame_times = _times(start, end, frame_every)
    shot_times = [start + (end - start) * i / max(1, snapshots - 1) for i in range(snapshots)]
    scene = Scene()
    whole = Scene()  # everything, for the bounds and the trajectories
    for _, r in records:
        whole.apply(r.topic, r.data)
    if factory is None and not whole.regions:  # a recording from before syn.Floor
        factory = load_factory()
    bounds = extent(whole, factory)
    fig, floor, panel = new_figure()
    gif_frames: list[bytes] = []
    written: dict[str, Any] = {"snapshots": [], "frames": 0}

    def snapshot() -> str:
        path = out / f"snapshot-{len(written['snapshots']):02d}.png"
        draw(fig, floor, panel, scene, factory, kinds, bounds=bounds)
        fig.savefig(path)
        return str(path)

    shots = iter(shot_times)
    next_shot = next(shots, None)
    want = iter(frame_times)
    next_frame = next(want, None)
    for t, r in records:
        while next_frame is not None and t > next_frame:
            gif_frames.append(_frame(fig, floor, panel, scene, factory, kinds, bounds))
            next_frame = next(want, None)
            if len(gif_frames) % 25 == 0:
                say(f"frame {len(gif_frames)} of {len(frame_times) + 1} (t = {t:.0f} s)")
        while next_shot is not None and t > next_shot:
            written["snapshots"].append(snapshot())
            next_shot = next(shots, None)
        scene.apply(r.topic, r.data)
    while next_shot is not None:  # the end
        written["snapshots"].append(snapshot())
        next_shot = next(shots, None)
    gif_frames.append(_frame(fig, floor, panel, scene, factory, kinds, bounds))
    say(f"{len(written['snapshots'])} snapshots; animating {len(gif_frames)} frames")
    written["animation"] = str(_animate(gif_frames, out, mp4))
    written["frames"] = len(gif_frames)
    written["gantt"] = str(_gantt(records, out / "gantt.png"))
    written["trajectories"] = str(_trajectories(whole, factory, bounds, out / "trajectories.png"))
    written["records"] = len(records)
    written["sim_seconds"] = end - start
    written["robots"] = sorted(whole.robots)
    return written


def _times(start: float, end: float, every: float) -> list[float]:
    n = int((end - start) / every)
    return [start + every * (k + 1) for k in range(n)]


def _frame(fig, floor, panel, scene, factory, kinds, bounds) -> bytes:
    draw(fig, floor, panel, scene, factory, kinds, bounds=bounds)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=50)
    return buf.getvalue()


def _animate(frames: list[bytes], out: Path, mp4: bool) -> Path:
    """The frames as an animated GIF (or an MP4 where ffmpeg is found)."""
    from matplotlib import image as mpimg
    from matplotlib.animation import FuncAnimation

    images = [mpimg.imread(io.BytesIO(f), format="png") for f in frames]
    h, w = images[0].shape[:2]
    fig = Figure(figsize=(w / 50, h / 50), dpi=50)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    shown = ax.imshow(images[0])

    def update(k: int):
        shown.set_data(images[k])
        return (shown,)

    anim = FuncAnimation(fig, update, frames=len(images), blit=True)
    if mp4 and FFMpegWriter.isAvailable():
        path = out / "run.mp4"
        anim.save(path, writer=FFMpegWriter(fps=10))
    else:
        path = out / "run.gif"
        anim.save(path, writer=PillowWriter(fps=10))
    return path


def _gantt(records: list[tuple[float, McapRecord]], path: Path) -> Path:
    """Each robot's behaviors over time (request to answer), and the assembly's steps."""
    asked: dict[tuple[str, int], tuple[float, str, str]] = {}  # (asker, query id) -> start
    bars: dict[str, list[tuple[float, float, str]]] = {}
    steps: dict[tuple[str, str], list[float]] = {}
    for t, r in records:
        d = r.data
        if r.topic == "beh.Request" and d.get("_kind") == "query":
            asked[(d["_sender"], d["_query_id"])] = (t, d["robot"], d["behavior"])
        elif r.topic == "beh.Result" and d.get("_kind") == "resp":
            for asker in d.get("_receivers", []):
                begun = asked.pop((asker, d["_query_id"]), None)
                if begun is not None:
                    bars.setdefault(begun[1], []).append((begun[0], t, begun[2]))
        elif r.topic == "syn.Progress":
            key = (d["step"], d["detail"])
            if d["state"] == "started":
                steps[key] = [t]
            elif key in steps and len(steps[key]) == 1:
                steps[key].append(t)
    robots = sorted(bars)
    lanes = robots + sorted({s for s, _ in steps})
    fig = Figure(figsize=(14, 1.2 + 0.35 * max(1, len(lanes))), dpi=90)
    ax = fig.add_axes((0.18, 0.12, 0.78, 0.8))
    for y, robot in enumerate(robots):
        for t0, t1, behavior in bars[robot]:
            ax.barh(y, max(t1 - t0, 0.05), left=t0, color=BEHAVIOR_COLOURS.get(behavior, "#999"))
    step_lanes = sorted({s for s, _ in steps})
    for (step, _detail), span in steps.items():
        if len(span) == 2:
            y = len(robots) + step_lanes.index(step)
            ax.barh(y, span[1] - span[0], left=span[0], color="#c8a165", edgecolor="k", lw=0.3)
    ax.set_yticks(range(len(lanes)), lanes, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("time (s)")
    ax.set_title("behaviors per robot (colour: behavior) and the assembly's steps", fontsize=9)
    handles = [
        Patch(color=c, label=b)
        for b, c in BEHAVIOR_COLOURS.items()
        if any(b == x[2] for v in bars.values() for x in v)
    ]
    if handles:
        ax.legend(handles=handles, fontsize=6, loc="lower right", ncol=4)
    fig.savefig(path)
    return path


def _trajectories(scene: Scene, factory: Factory | None, bounds, path: Path) -> Path:
    """Every robot's path in a colour of its own, over the regions (named), to scale."""
    fig = Figure(figsize=(12, 7), dpi=90)
    ax = fig.add_axes((0.06, 0.08, 0.76, 0.86))
    draw_regions(ax, regions_of(scene, factory))
    colours = robot_colours(list(scene.robots))
    for r in sorted(scene.robots.values(), key=lambda r: r.name):
        if r.trail:
            xs, ys = zip(*r.trail)
            ax.plot(xs, ys, lw=1.0, label=r.name, color=colours[r.name], alpha=0.9)
            ax.plot(xs[:1], ys[:1], "s", ms=4, color=colours[r.name])
            ax.plot(xs[-1:], ys[-1:], "o", ms=4, color=colours[r.name])
    x0, x1, y0, y1 = bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    # Beside the floor, not over it: a square where each path starts, a dot where it ends.
    ax.legend(
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        title="robot (square: start, dot: end)",
        title_fontsize=7,
    )
    ax.set_title("trajectories", fontsize=9)
    fig.savefig(path)
    return path


def main(recording: str, out_dir: str, snapshots: int, every: float, mp4: bool) -> int:
    try:
        result = render(
            recording, out_dir, snapshots, every, mp4, progress=lambda s: print(f"render: {s}")
        )
    except (ValueError, FileNotFoundError) as exc:
        print(f"syndicate render: {exc}", flush=True)
        return 1
    print(json.dumps(result, indent=2))
    return 0
