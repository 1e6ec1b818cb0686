"""Relating a real robot's frame and clock to the simulation's, from observations.

- :func:`fit_transform`: the 2D rigid transform from paired observations (the
  real robot driven to three or more points; its reported poses against where
  the simulation has it), least squares (Kabsch in the plane), with the fit's
  residual.
- :func:`fit_clock`: the offset and rate relating the real robot's clock to the
  bus clock, from exchanged timestamps as NTP does (the local send and receive
  times bracket the remote reading), with the estimate's uncertainty.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from simulator.geometry import Pose, wrap


@dataclass(frozen=True)
class TransformFit:
    """``transform`` maps the real robot's frame into the simulation's:
    ``sim = transform.compose(real)``."""

    transform: Pose
    residual_m: float  # RMS distance between the mapped real points and the sim points
    residual_rad: float  # RMS heading difference (0 when headings were not given)
    points: int


def fit_transform(
    sim: Sequence[Pose | tuple[float, float]], real: Sequence[Pose | tuple[float, float]]
) -> TransformFit:
    """The rigid transform taking ``real`` observations onto ``sim`` ones (least squares).

    Raises:
        ValueError: fewer than three pairs, unequal lengths, or all points in one place.
    """
    if len(sim) != len(real):
        raise ValueError(f"paired observations: {len(sim)} sim against {len(real)} real")
    if len(sim) < 3:
        raise ValueError(f"a frame fit needs at least 3 paired points, got {len(sim)}")
    s = [(p.x, p.y) if isinstance(p, Pose) else (float(p[0]), float(p[1])) for p in sim]
    r = [(p.x, p.y) if isinstance(p, Pose) else (float(p[0]), float(p[1])) for p in real]
    n = len(s)
    sx, sy = sum(p[0] for p in s) / n, sum(p[1] for p in s) / n
    rx, ry = sum(p[0] for p in r) / n, sum(p[1] for p in r) / n
    # The rotation maximising the correlation of the centred sets (2D Kabsch).
    num = den = 0.0
    spread = 0.0
    for (ax, ay), (bx, by) in zip(s, r):
        ax, ay, bx, by = ax - sx, ay - sy, bx - rx, by - ry
        num += bx * ay - by * ax
        den += bx * ax + by * ay
        spread += bx * bx + by * by
    if spread < 1e-12:
        raise ValueError("a frame fit needs points apart from each other, got one place")
    theta = math.atan2(num, den)
    c, si = math.cos(theta), math.sin(theta)
    tx, ty = sx - (c * rx - si * ry), sy - (si * rx + c * ry)
    t = Pose(tx, ty, theta)
    res = math.sqrt(
        sum(
            (ax - t.apply(bx, by)[0]) ** 2 + (ay - t.apply(bx, by)[1]) ** 2
            for (ax, ay), (bx, by) in zip(s, r)
        )
        / n
    )
    headings = [(a, b) for a, b in zip(sim, real) if isinstance(a, Pose) and isinstance(b, Pose)]
    res_th = (
        math.sqrt(sum(wrap(a.theta - (b.theta + theta)) ** 2 for a, b in headings) / len(headings))
        if headings
        else 0.0
    )
    return TransformFit(t, res, res_th, n)


@dataclass(frozen=True)
class ClockFit:
    """``remote = offset + rate * local``, local the bus clock (s)."""

    offset: float
    rate: float
    offset_sd: float  # s: the estimate's uncertainty (1 sigma), at the samples' mean time
    rate_sd: float
    samples: int
    t_mean: float  # s, bus clock: where the offset's uncertainty is smallest

    def to_local(self, remote: float) -> float:
        """A remote timestamp on the bus clock."""
        return (remote - self.offset) / self.rate

    def to_remote(self, local: float) -> float:
        return self.offset + self.rate * local


def fit_clock(samples: Sequence[tuple[float, float, float]]) -> ClockFit:
    """The clock relation from exchanged timestamps, each ``(sent, remote, received)``:
    the bus clock when a probe was sent, the remote clock's reading in its answer, and the
    bus clock when the answer came. As NTP does, the remote reading is taken at the
    midpoint; half the round trip bounds its error, and samples are weighted by it.

    Raises:
        ValueError: fewer than two samples, or all at one time.
    """
    if len(samples) < 2:
        raise ValueError(f"a clock fit needs at least 2 exchanges, got {len(samples)}")
    pts = []
    for sent, remote, received in samples:
        if received < sent:
            raise ValueError(f"an exchange received ({received}) before it was sent ({sent})")
        half = (received - sent) / 2
        pts.append(((sent + received) / 2, remote, max(half, 1e-6)))
    # The midpoint is off by at most half the round trip, uniformly: sigma = half / sqrt(3).
    w = [3.0 / (h * h) for _, _, h in pts]
    sw = sum(w)
    xm = sum(wi * x for wi, (x, _, _) in zip(w, pts)) / sw
    ym = sum(wi * y for wi, (_, y, _) in zip(w, pts)) / sw
    sxx = sum(wi * (x - xm) ** 2 for wi, (x, _, _) in zip(w, pts))
    if sxx <= 0:
        raise ValueError("a clock fit needs exchanges at different times")
    sxy = sum(wi * (x - xm) * (y - ym) for wi, (x, y, _) in zip(w, pts))
    rate = sxy / sxx
    offset = ym - rate * xm
    # Weighted least squares: the parameters' variances, scaled up when the scatter about
    # the line is larger than the round trips account for (reduced chi-square above 1).
    n = len(pts)
    chi2 = sum(wi * (y - offset - rate * x) ** 2 for wi, (x, y, _) in zip(w, pts))
    scale = max(chi2 / (n - 2), 1.0) if n > 2 else 1.0
    sd_mean = math.sqrt(scale / sw)
    rate_sd = math.sqrt(scale / sxx)
    return ClockFit(offset, rate, sd_mean, rate_sd, n, xm)
