"""Finding wheels in model geometry: cylinder-like pieces, grouped, paired into axles.

A tyre is a connected piece whose bounding box has two equal sides (its diameter) and a
shorter third (its width, along the axle), and whose outline seen along the axle is
round. Rims, hubs, spokes and a second tyre of a dual wheel are grouped with the tyre
they sit in. Wheels pair up left/right (same radius, same height and position along the
car, apart along their common axle axis) into axles; a car has two.

All coordinates here are the model's own (its axes and units).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from realtime.fit.loading import ModelGeometry

ROUND_BINS = 24
MIN_ROUNDNESS = 0.9
EQUAL_SIDES = 0.95
WIDTH_RANGE = (0.05, 0.85)  # width / diameter of a tyre


@dataclass
class Cylinder:
    """A cylinder-like piece: axis index (0, 1, 2 = model X, Y, Z), size and roundness."""

    component: int
    axis: int
    center: np.ndarray  # (3,) model units
    radius: float
    axial: tuple[float, float]  # tread extent along the axis
    roundness: float

    @property
    def width(self) -> float:
        return self.axial[1] - self.axial[0]


@dataclass
class WheelGroup:
    """One wheel: its tyre (largest cylinder), and every piece grouped with it."""

    tyre: Cylinder
    components: set[int] = field(default_factory=set)
    axial: tuple[float, float] = (0.0, 0.0)
    label: str | None = None  # position read from node names, if any

    @property
    def axis(self) -> int:
        return self.tyre.axis

    @property
    def radius(self) -> float:
        return self.tyre.radius

    @property
    def width(self) -> float:
        return self.axial[1] - self.axial[0]

    @property
    def center(self) -> np.ndarray:
        c = self.tyre.center.copy()
        c[self.axis] = (self.axial[0] + self.axial[1]) / 2
        return c

    def plane(self) -> list[int]:
        return [i for i in range(3) if i != self.axis]


def find_cylinders(geometry: ModelGeometry, pool: np.ndarray | None = None) -> list[Cylinder]:
    """Every cylinder-like component (among ``pool``, default all), largest first."""
    lo, hi = geometry.component_bounds()
    ext = hi - lo
    indices = np.arange(geometry.component_count) if pool is None else np.asarray(pool)
    found = []
    for comp in indices:
        e = ext[comp]
        if not np.all(np.isfinite(e)):
            continue
        best = None
        for k in range(3):
            a, b = [i for i in range(3) if i != k]
            d = max(e[a], e[b])
            if d <= 0 or min(e[a], e[b]) / d < EQUAL_SIDES:
                continue
            if not WIDTH_RANGE[0] * d < e[k] < WIDTH_RANGE[1] * d:
                continue
            if best is None or e[k] < e[best]:
                best = k
        if best is None:
            continue
        cyl = _measure(geometry.component_vertices(int(comp)), int(comp), best,
                       (lo[comp] + hi[comp]) / 2)
        if cyl is not None:
            found.append(cyl)
    found.sort(key=lambda c: -c.radius)
    return found


def _measure(points: np.ndarray, comp: int, axis: int, center: np.ndarray) -> Cylinder | None:
    a, b = [i for i in range(3) if i != axis]
    du, dv = points[:, a] - center[a], points[:, b] - center[b]
    rad = np.hypot(du, dv)
    ang = ((np.arctan2(dv, du) + np.pi) / (2 * np.pi) * ROUND_BINS).astype(int) % ROUND_BINS
    outline = np.zeros(ROUND_BINS)
    np.maximum.at(outline, ang, rad)
    radius = float(outline.max())
    if radius <= 0:
        return None
    roundness = float(outline.min() / radius)
    if roundness < MIN_ROUNDNESS:
        return None
    tread = points[rad > 0.8 * radius, axis]
    return Cylinder(comp, axis, center.copy(), radius, (float(tread.min()), float(tread.max())),
                    roundness)


def group_wheels(geometry: ModelGeometry, cylinders: list[Cylinder],
                 members: np.ndarray | None = None) -> list[WheelGroup]:
    """Group cylinders into wheels, then add every piece that sits inside a wheel.

    ``members`` limits which components may join a wheel (default: all).
    """
    wheels: list[WheelGroup] = []
    for cyl in cylinders:
        host = None
        for w in wheels:
            if w.axis != cyl.axis:
                continue
            a, b = w.plane()
            off = np.hypot(cyl.center[a] - w.tyre.center[a], cyl.center[b] - w.tyre.center[b])
            if off > 0.1 * w.radius:
                continue
            inside = w.axial[0] - 0.05 * w.radius <= cyl.center[cyl.axis] <= (
                w.axial[1] + 0.05 * w.radius)
            gap = max(cyl.axial[0] - w.axial[1], w.axial[0] - cyl.axial[1])
            dual = abs(cyl.radius - w.radius) < 0.05 * w.radius and gap < 0.6 * w.width
            if inside and cyl.radius <= w.radius * 1.02 or dual:
                host = w
                break
        if host is None:
            wheels.append(WheelGroup(cyl, {cyl.component}, cyl.axial))
        else:
            host.components.add(cyl.component)
            if abs(cyl.radius - host.radius) < 0.05 * host.radius:
                host.axial = (min(host.axial[0], cyl.axial[0]), max(host.axial[1], cyl.axial[1]))
    lo, hi = geometry.component_bounds()
    allowed = np.ones(geometry.component_count, bool)
    if members is not None:
        allowed[:] = False
        allowed[members] = True
    for w in wheels:
        a, b = w.plane()
        c, r, k = w.tyre.center, w.radius * 1.02, w.axis
        margin = 0.3 * max(w.width, 0.05 * w.radius)
        inside = (allowed
                  & (lo[:, a] >= c[a] - r) & (hi[:, a] <= c[a] + r)
                  & (lo[:, b] >= c[b] - r) & (hi[:, b] <= c[b] + r)
                  & (lo[:, k] >= w.axial[0] - margin) & (hi[:, k] <= w.axial[1] + margin))
        w.components |= {int(i) for i in np.flatnonzero(inside)}
    return wheels


@dataclass
class Axle:
    """A left/right pair of wheels on one axle axis (order: lower, higher coordinate)."""

    wheels: tuple[WheelGroup, WheelGroup]

    @property
    def center(self) -> np.ndarray:
        return (self.wheels[0].center + self.wheels[1].center) / 2

    @property
    def radius(self) -> float:
        return (self.wheels[0].radius + self.wheels[1].radius) / 2


def pair_axles(wheels: list[WheelGroup]) -> tuple[int | None, list[Axle], list[WheelGroup]]:
    """Pair wheels left/right. Returns (axle axis, axles, wheels left unpaired).

    The axle axis is the one along which most wheels pair up; wheels on other axes (spare
    wheels, headlights that look like discs) stay unpaired.
    """
    best: tuple[int, int | None, list[Axle], list[WheelGroup]] = (-1, None, [], wheels)
    for axis in range(3):
        pool = [w for w in wheels if w.axis == axis]
        pairs: list[tuple[float, int, int]] = []
        for i in range(len(pool)):
            for j in range(i + 1, len(pool)):
                wi, wj = pool[i], pool[j]
                r = max(wi.radius, wj.radius)
                if abs(wi.radius - wj.radius) > 0.05 * r:
                    continue
                a, b = wi.plane()
                ci, cj = wi.center, wj.center
                off = np.hypot(ci[a] - cj[a], ci[b] - cj[b])
                apart = abs(ci[axis] - cj[axis])
                if off > 0.25 * r or apart < max(wi.width, wj.width) + 0.2 * r:
                    continue
                pairs.append((off / r + abs(wi.radius - wj.radius) / r, i, j))
        pairs.sort()
        used: set[int] = set()
        axles = []
        for _, i, j in pairs:
            if i in used or j in used:
                continue
            used |= {i, j}
            lo_w, hi_w = sorted((pool[i], pool[j]), key=lambda w: w.center[axis])
            axles.append(Axle((lo_w, hi_w)))
        score = 2 * len(axles)
        if score > best[0]:
            rest = [w for w in wheels if w.axis != axis] + [
                w for n, w in enumerate(pool) if n not in used]
            best = (score, axis, axles, rest)
    return best[1], best[2], best[3]
