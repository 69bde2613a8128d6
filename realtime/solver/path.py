"""Intent path (the Bezier rig): cubic Bezier segments between driver keys.

Between keys i and i+1: P0 = p_i, P1 = p_i + tan_out_i * f_i, P2 = p_{i+1} - tan_in_{i+1} *
f_{i+1}, P3 = p_{i+1}, with f the key's forward unit vector, negated when the segment is
driven in reverse. Handles lie on the keys' forward axes, so the path is G1 at keys.
Arc-length tables map distance along a segment to its Bezier parameter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from realtime.model.take import DriverKey

TABLE_SAMPLES = 129  # per segment, uniform in the Bezier parameter


def forward(psi: np.ndarray) -> np.ndarray:
    """Unit forward vectors (..., 2) for headings psi: psi = 0 faces +Y, CCW positive."""
    return np.stack([-np.sin(psi), np.cos(psi)], axis=-1)


@dataclass(frozen=True)
class BezierPath:
    """A vehicle's intent path. S segments for K = S + 1 keys."""

    control: np.ndarray  # (S, 4, 2) control points
    direction: np.ndarray  # (S,) +1 forward, -1 reverse
    length: np.ndarray  # (S,) arc length of each segment (0 for a hold)
    start: np.ndarray  # (K,) cumulative travel distance at each key
    key_xy: np.ndarray  # (K, 2)
    key_heading: np.ndarray  # (K,)
    table_u: np.ndarray  # (TABLE_SAMPLES,) parameter samples
    table_s: np.ndarray  # (S, TABLE_SAMPLES) arc length at each sample

    @property
    def total_length(self) -> float:
        return float(self.start[-1])

    def locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and local arc length for travel distances s (any shape)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.total_length)
        seg = np.searchsorted(self.start, s, side="right") - 1
        seg = np.clip(seg, 0, len(self.length) - 1)
        return seg, s - self.start[seg]

    def param(self, seg: np.ndarray, local_s: np.ndarray) -> np.ndarray:
        """Bezier parameter u for local arc length on each segment (vectorised)."""
        table = self.table_s[seg]  # (..., N)
        n = TABLE_SAMPLES
        # Binary search per element: the tables are monotone in u.
        idx = np.clip(
            np.sum(table <= local_s[..., None], axis=-1) - 1, 0, n - 2
        )
        s0 = np.take_along_axis(table, idx[..., None], -1)[..., 0]
        s1 = np.take_along_axis(table, idx[..., None] + 1, -1)[..., 0]
        span = np.where(s1 > s0, s1 - s0, 1.0)
        frac = np.clip((local_s - s0) / span, 0.0, 1.0)
        return (idx + frac) / (n - 1)

    def evaluate(self, seg: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """Position (..., 2), vehicle heading, and vehicle curvature at (segment, u).

        Heading is the direction the vehicle faces (the tangent, turned by pi in reverse);
        vehicle curvature is d(heading)/d(signed distance), the bicycle model's kappa.
        Hold segments (zero length) return the key's position and heading.
        """
        c = self.control[seg]  # (..., 4, 2)
        u = u[..., None]
        w = 1.0 - u
        pos = w**3 * c[..., 0, :] + 3 * w**2 * u * c[..., 1, :] + 3 * w * u**2 * c[..., 2, :] \
            + u**3 * c[..., 3, :]
        d1 = 3 * (w**2 * (c[..., 1, :] - c[..., 0, :]) + 2 * w * u * (c[..., 2, :] - c[..., 1, :])
                  + u**2 * (c[..., 3, :] - c[..., 2, :]))
        d2 = 6 * (w * (c[..., 2, :] - 2 * c[..., 1, :] + c[..., 0, :])
                  + u * (c[..., 3, :] - 2 * c[..., 2, :] + c[..., 1, :]))
        direction = self.direction[seg]
        speed2 = np.sum(d1 * d1, axis=-1)
        hold = self.length[seg] <= 0.0
        tangent_heading = np.arctan2(-d1[..., 0], d1[..., 1])
        heading = np.where(direction > 0, tangent_heading, tangent_heading + np.pi)
        heading = np.where(hold, self.key_heading[seg], heading)
        cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            geometric = np.where(speed2 > 1e-18, cross / np.maximum(speed2, 1e-18) ** 1.5, 0.0)
        curvature = np.where(hold, 0.0, geometric * direction)
        return pos, heading, curvature

    def at_distance(self, s: np.ndarray) -> tuple[np.ndarray, ...]:
        seg, local = self.locate(s)
        return self.evaluate(seg, self.param(seg, local))


def build_path(keys: tuple[DriverKey, ...] | list[DriverKey]) -> BezierPath:
    """Bezier segments and arc-length tables for a vehicle's keys (at least one key)."""
    xy = np.array([[k.x, k.y] for k in keys], dtype=float)
    heading = np.array([k.heading for k in keys], dtype=float)
    if len(keys) == 1:  # a parked vehicle: one hold segment
        xy = np.vstack([xy, xy])
        heading = np.concatenate([heading, heading])
        keys = [keys[0], keys[0]]
    direction = np.array([-1.0 if k.reverse else 1.0 for k in keys[1:]])
    f = forward(heading)
    p0, p3 = xy[:-1], xy[1:]
    chord = np.linalg.norm(p3 - p0, axis=1)
    direction = _holds_keep_direction(direction, chord <= 1e-9)
    auto = chord / 3.0
    out_len = np.array([k.tan_out if k.tan_out is not None else np.nan for k in keys[:-1]])
    in_len = np.array([k.tan_in if k.tan_in is not None else np.nan for k in keys[1:]])
    out_len = np.where(np.isnan(out_len), auto, out_len)
    in_len = np.where(np.isnan(in_len), auto, in_len)
    hold = chord <= 1e-9
    out_len = np.where(hold, 0.0, out_len)
    in_len = np.where(hold, 0.0, in_len)
    p1 = p0 + (out_len * direction)[:, None] * f[:-1]
    p2 = p3 - (in_len * direction)[:, None] * f[1:]
    control = np.stack([p0, p1, p2, p3], axis=1)

    u = np.linspace(0.0, 1.0, TABLE_SAMPLES)
    w = 1.0 - u
    basis = np.stack([w**3, 3 * w**2 * u, 3 * w * u**2, u**3], axis=1)  # (N, 4)
    samples = np.einsum("nj,sjd->snd", basis, control)  # (S, N, 2)
    steps = np.linalg.norm(np.diff(samples, axis=1), axis=2)
    table_s = np.concatenate([np.zeros((len(control), 1)), np.cumsum(steps, axis=1)], axis=1)
    length = np.where(hold, 0.0, table_s[:, -1])
    start = np.concatenate([[0.0], np.cumsum(length)])
    return BezierPath(
        control=control,
        direction=direction,
        length=length,
        start=start,
        key_xy=xy,
        key_heading=heading,
        table_u=u,
        table_s=table_s,
    )


def _holds_keep_direction(direction: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """A hold is driven in the gear of the segment before it (or after, at the start),
    so stopping and moving off again is never mistaken for a change of direction."""
    out = direction.copy()
    moving = np.flatnonzero(~hold)
    if len(moving) == 0:
        return np.ones_like(direction)
    for i in np.flatnonzero(hold):
        before = moving[moving < i]
        out[i] = out[before[-1]] if len(before) else direction[moving[0]]
    return out
