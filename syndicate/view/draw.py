"""Drawing a :class:`~syndicate.view.scene.Scene` with matplotlib: the floor to scale.

The factory's regions (the workspaces) with their names, the parts (spars
with their posts, ribs; placed ribs darker), every robot's base by kind with
its tool and name, a dot where each holder grips its part, the trails, and
beside the floor the steps under way and the task trees with each node's
state. Everything is drawn on the figure given (Agg for files, any
interactive backend for a window).
"""

from __future__ import annotations

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch as Swatch
from matplotlib.patches import Polygon as Patch

from simulator.model import RobotKind, load_kinds
from syndicate.view.scene import RegionView, RobotView, Scene
from syndicate.world import Factory

KIND_COLOURS = {
    "spar-carrier": "#1f77b4",
    "rib-carrier": "#2ca02c",
    "rib-catcher": "#d62728",
}
PART_COLOURS = {"spar": "#c8a165", "rib": "#6b8fb8"}
STATUS_COLOURS = {
    "achieved": "#2ca02c",
    "failed": "#d62728",
    "terminated": "#7f7f7f",
    "achieving": "#1f77b4",
    "expanding": "#9467bd",
    "handling": "#9467bd",
}


LEGEND_TOP = 0.2  # the panel's text stops here (axes fraction): the legend is below


def regions_of(scene: Scene, factory: Factory | None) -> list[RegionView]:
    """The regions to draw: the run's own (``syn.Floor`` in the scene), else the factory's."""
    if scene.regions:
        return list(scene.regions.values())
    if factory is None:
        return []
    shapes = [(r.name, r.kind, r.polygon) for r in factory.regions.values()]
    shapes += [(n, "obstacle", g) for n, g in factory.obstacles.items()]
    return [RegionView(n, k, [(x, y) for x, y in g.exterior.coords[:-1]]) for n, k, g in shapes]


def robot_outlines(
    robot: RobotView, kinds: dict[str, RobotKind]
) -> tuple[list[list[tuple[float, float]]], list[list[tuple[float, float]]]]:
    """A robot's base outlines and its tool and arm outlines, in the world frame (from the
    run's own ``sim.Layout``, else the kind's data; empty: unknown)."""
    if robot.footprint:
        base, tools = robot.footprint, [*robot.arm, robot.tool]
    else:
        kind = kinds.get(robot.kind)
        if kind is None:
            return [], []
        base = [s.vertices() for s in kind.footprint]
        tools = [s.vertices() for s in (*kind.arm, kind.tool)]
    at = robot.pose.apply
    return [[at(*v) for v in o] for o in base], [[at(*v) for v in o] for o in tools if o]


def tool_centre(robot: RobotView, kinds: dict[str, RobotKind]) -> tuple[float, float] | None:
    """Where a robot's tool grips, in the world frame (None: its kind is not known)."""
    if robot.tool:
        xs, ys = zip(*robot.tool)
        return robot.pose.apply(sum(xs) / len(xs), sum(ys) / len(ys))
    kind = kinds.get(robot.kind)
    return robot.pose.apply(*kind.tool.center) if kind is not None else None


def robot_colours(names: list[str]) -> dict[str, str]:
    """One distinguishable colour per robot: matplotlib's tab10, then tab20's lighter
    shades, then tab20b (neighbours in the list differ in hue first)."""
    from matplotlib import colormaps

    palette = [
        *colormaps["tab10"].colors,
        *colormaps["tab20"].colors[1::2],
        *colormaps["tab20b"].colors,
    ]
    out = {}
    for i, name in enumerate(sorted(names)):
        r, g, b = palette[i % len(palette)][:3]
        out[name] = f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"
    return out


def new_figure() -> tuple[Figure, Axes, Axes]:
    """A figure with the floor on the left and the text panel on the right."""
    fig = Figure(figsize=(14, 7), dpi=90)
    floor = fig.add_axes((0.04, 0.06, 0.64, 0.88))
    panel = fig.add_axes((0.70, 0.06, 0.29, 0.88))
    panel.set_axis_off()
    return fig, floor, panel


def extent(scene: Scene, factory: Factory | None) -> tuple[float, float, float, float]:
    """The floor's bounds: the regions and what the scene holds, with a margin."""
    xs, ys = [], []
    for r in regions_of(scene, factory):
        xs += [x for x, _ in r.outline]
        ys += [y for _, y in r.outline]
    for r in scene.robots.values():
        for x, y in [*r.trail, (r.pose.x, r.pose.y)]:
            xs.append(x)
            ys.append(y)
    for p in scene.parts.values():
        for o in p.world_outlines():
            xs += [v[0] for v in o]
            ys += [v[1] for v in o]
    if not xs:
        return -1.0, 1.0, -1.0, 1.0
    return min(xs) - 0.5, max(xs) + 0.5, min(ys) - 0.5, max(ys) + 0.5


def draw(
    fig: Figure,
    floor: Axes,
    panel: Axes,
    scene: Scene,
    factory: Factory | None = None,
    kinds: dict[str, RobotKind] | None = None,
    title: str = "",
    bounds: tuple[float, float, float, float] | None = None,
) -> None:
    """Draw the scene (clearing what was drawn before)."""
    kinds = kinds if kinds is not None else load_kinds()
    floor.clear()
    panel.clear()
    panel.set_axis_off()
    x0, x1, y0, y1 = bounds or extent(scene, factory)
    floor.set_xlim(x0, x1)
    floor.set_ylim(y0, y1)
    floor.set_aspect("equal")
    floor.set_xlabel("x (m)")
    floor.set_ylabel("y (m)")
    draw_regions(floor, regions_of(scene, factory))
    for r in scene.robots.values():
        if len(r.trail) > 1:
            xs, ys = zip(*r.trail)
            floor.plot(xs, ys, lw=0.6, color=KIND_COLOURS.get(r.kind, "#555"), alpha=0.35)
    for p in scene.parts.values():
        colour = PART_COLOURS.get(p.kind, "#999999")
        for o in p.world_outlines():
            floor.add_patch(
                Patch(
                    o,
                    closed=True,
                    fc=colour,
                    ec="#333",
                    lw=0.4,
                    alpha=1.0 if p.placed or p.holders else 0.75,
                    zorder=3,
                )
            )
    for r in scene.robots.values():
        colour = KIND_COLOURS.get(r.kind, "#555")
        base, tools = robot_outlines(r, kinds)
        if not base:
            floor.plot([r.pose.x], [r.pose.y], "o", color=colour, zorder=4)
        for pts in base:
            floor.add_patch(
                Patch(pts, closed=True, fc=colour, ec="k", lw=0.5, alpha=0.55, zorder=2)
            )
        for pts in tools:
            floor.add_patch(Patch(pts, closed=True, fc="none", ec=colour, lw=0.8, zorder=4))
        floor.text(
            r.pose.x,
            r.pose.y,
            r.name.replace("spar-carrier-", "sc").replace("rib-", "r"),
            fontsize=6,
            ha="center",
            va="center",
            zorder=5,
        )
    for p in scene.parts.values():
        for holder in p.holders:
            rob = scene.robots.get(holder)
            at = tool_centre(rob, kinds) if rob is not None else None
            if at is not None:
                floor.plot([at[0]], [at[1]], "o", ms=3, color="k", zorder=6)
    for c in scene.collisions:
        floor.plot([c["x"]], [c["y"]], "x", ms=8, color="red", zorder=7)
    floor.set_title(title or f"t = {scene.time:7.2f} s (simulated)", fontsize=10, loc="left")
    _panel(panel, scene)
    _legend(panel, scene)


def draw_regions(ax: Axes, regions: list[RegionView]) -> None:
    """The regions, light grey, each with its name at the top of its outline; obstacles
    (pillars, racks, walls) dark, unnamed."""
    for r in regions:
        if r.kind == "obstacle":
            ax.add_patch(Patch(r.outline, closed=True, fc="#555555", ec="#333333", lw=0.8))
            continue
        ax.add_patch(Patch(r.outline, closed=True, fc="#f4f4f4", ec="#bbbbbb", lw=0.8))
        xs = [x for x, _ in r.outline]
        top = max(y for _, y in r.outline)
        ax.text((min(xs) + max(xs)) / 2, top - 0.25, r.name, ha="center", fontsize=7, color="#888")


def _legend(panel: Axes, scene: Scene) -> None:
    """What the colours and marks mean: the kinds on the floor, the parts' states, a hold
    and a collision, and the task states in the panel."""
    kinds = sorted({r.kind for r in scene.robots.values() if r.kind})
    handles: list = [
        Swatch(fc=KIND_COLOURS.get(k, "#555"), alpha=0.55, ec="k", label=k) for k in kinds
    ]
    handles += [
        Swatch(fc=PART_COLOURS["spar"], ec="#333", label="spar"),
        Swatch(fc=PART_COLOURS["rib"], ec="#333", label="rib (lighter: loose)"),
        Line2D([], [], marker="o", ms=3, color="k", lw=0, label="a hold"),
        Line2D([], [], marker="x", ms=7, color="red", lw=0, label="a collision"),
    ]
    handles += [
        Line2D([], [], color=c, lw=3, label=f"task {status}")
        for status, c in STATUS_COLOURS.items()
    ]
    panel.legend(handles=handles, loc="lower left", fontsize=6, ncol=2, frameon=False)


def _panel(panel: Axes, scene: Scene) -> None:
    lines: list[tuple[str, str, float]] = []  # text, colour, indent
    steps = scene.current_steps()
    lines.append(("Now", "k", 0.0))
    lines += [(s, "#1f77b4", 0.02) for s in steps] or [("-", "#888", 0.02)]
    done = [s for s in scene.steps if s["state"] != "started"][-4:]
    if done:
        lines.append(("Done", "k", 0.0))
        lines += [(f"{s['step']}: {s['detail']}", "#2ca02c", 0.02) for s in done]
    tasks = scene.task_lines(limit=30)
    if tasks:
        lines.append(("Tasks", "k", 0.0))
        for depth, text, status in tasks:
            lines.append(
                (f"{text}  [{status}]", STATUS_COLOURS.get(status, "#444"), 0.02 + 0.03 * depth)
            )
    y = 0.99
    for text, colour, indent in lines:
        weight = "bold" if indent == 0.0 else "normal"
        panel.text(
            indent,
            y,
            text,
            fontsize=7,
            color=colour,
            weight=weight,
            va="top",
            transform=panel.transAxes,
            clip_on=True,
        )
        y -= 0.024
        if y < LEGEND_TOP:  # the legend's place, at the bottom
            break
