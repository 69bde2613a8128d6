"""The procedural solver: driver keys -> motion, for one vehicle or many at once.

Pipeline (DESIGN "The solver pipeline"): intent path and timing (Bezier rig) -> limits
(zero rig) -> ground (GD rig) -> secondary motion -> wheels. Pure functions of
(rig, keys, terrain); no clock is read and nothing touches GL.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from realtime.model.rig import Rig
from realtime.model.take import DriverKey
from realtime.solver.ground import ground_stage
from realtime.solver.intent import distance_table, intent_motion
from realtime.solver.limits import integrate_zero_rig
from realtime.solver.motion import KeyReport, Motion
from realtime.solver.rigarrays import RigArrays
from realtime.solver.secondary import secondary_angles
from realtime.solver.transforms import compose, rot_x, rot_y, rot_z
from realtime.solver.wheels import ackermann, spin

__all__ = ["Motion", "pose_from_trajectory", "solve", "solve_many"]

Keys = Sequence[DriverKey]
REACHED = 0.01  # m along the path: a key counts as reached this close


def frame_count_for(keys_list: Sequence[Keys], fps: float) -> int:
    last = max((keys[-1].t for keys in keys_list if len(keys)), default=0.0)
    return int(np.floor(last * fps + 1e-9)) + 1


def solve(rig: Rig, keys: Keys, terrain: object | None = None, fps: float = 24.0,
          frames: int | None = None) -> Motion:
    """Solve one vehicle: frames 0..frames-1 at ``fps`` (default: up to its last key)."""
    return solve_many([rig], [keys], terrain=terrain, fps=fps, frames=frames)[0]


def solve_many(rigs: Sequence[Rig], keys_list: Sequence[Keys], terrain: object | None = None,
               fps: float = 24.0, frames: int | None = None,
               names: Sequence[str] | None = None) -> list[Motion]:
    """Solve every vehicle on one shared timeline (default: up to the latest key).

    Vehicles hold their first key's pose before it and their last key's after it.
    """
    if len(rigs) != len(keys_list):
        raise ValueError(f"{len(rigs)} rigs but {len(keys_list)} key lists")
    if not rigs:
        return []
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    frames = frame_count_for(keys_list, fps) if frames is None else int(frames)
    if frames < 1:
        raise ValueError(f"frames must be at least 1, got {frames}")
    names = list(names) if names is not None else [r.name for r in rigs]
    time = np.arange(frames) / fps
    dt = 1.0 / fps
    arrays = RigArrays.from_rigs(list(rigs))
    intents = [intent_motion(keys, time, min(3.0, r.max_brake))
               for keys, r in zip(keys_list, rigs, strict=True)]
    tables = [distance_table(it) for it in intents]

    v = len(rigs)
    intent_block = np.stack([
        np.stack([it.xy[:, 0], it.xy[:, 1], it.heading, it.curvature, it.speed, it.distance])
        for it in intents
    ])
    seg_dir = []
    for it in intents:
        seg = np.clip(np.searchsorted(it.timing.times, time, side="right") - 1, 0,
                      len(it.timing.times) - 2)
        seg_dir.append(it.path.direction[seg])
    n_max = max(len(t.x) for t in tables)
    table_block = np.zeros((v, 5, n_max))
    for i, t in enumerate(tables):
        rows = np.stack([t.x, t.y, t.heading, t.curvature, t.direction])
        table_block[i, :, : len(t.x)] = rows
        table_block[i, :, len(t.x):] = rows[:, -1:]
    runs = [_runs(it, time) for it in intents]
    r_max = max(len(r[1]) for r in runs)
    stops = np.zeros((v, r_max + 1))
    run_dir = np.ones((v, r_max))
    run_rests = np.ones((v, r_max))
    for i, (starts, dirs, rests, _) in enumerate(runs):
        stops[i, : len(starts)], stops[i, len(starts):] = starts, starts[-1]
        run_dir[i, : len(dirs)], run_dir[i, len(dirs):] = dirs, dirs[-1]
        run_rests[i, : len(rests)], run_rests[i, len(rests):] = rests, rests[-1]
    intent_run = np.stack([r[3] for r in runs])
    limits = np.stack([arrays.wheelbase, arrays.max_speed, arrays.max_steer,
                       arrays.max_steer_rate, arrays.max_accel, arrays.max_brake], axis=1)
    limits = np.where(np.isfinite(limits), limits, 1e300)
    out = np.zeros((v, 6, frames))
    flags = np.zeros((v, frames), dtype=np.int64)
    integrate_zero_rig(
        dt, intent_block, np.stack(seg_dir), table_block,
        np.array([len(t.x) for t in tables], dtype=np.int64),
        np.array([t.step for t in tables]), stops, run_dir, run_rests, intent_run, limits, out,
        flags,
    )
    x, y, psi, speed, steer, progress = (out[:, i] for i in range(6))
    pose = _pose(list(rigs), arrays, time, x, y, psi, speed, steer, terrain)
    motions = []
    for i in range(v):
        it = intents[i]
        report = _key_report(keys_list[i], it, time, progress[i], x[i], y[i])
        motions.append(_motion(names[i], fps, time, pose, i, it.xy, it.heading, flags[i], report))
    return motions


def _runs(intent, time: np.ndarray) -> tuple[np.ndarray, ...]:
    """Split the path at its stops (keys where the timing slope is zero).

    Returns the distance where each run starts plus the end (R + 1,), each run's
    direction (R,), whether it ends at rest (R,), and the intent's run per frame (F,).
    """
    timing, path = intent.timing, intent.path
    stop_keys = np.flatnonzero(timing.slope <= 0.0)
    stop_keys = np.union1d(stop_keys, [0, len(timing.times) - 1])
    first_seg = np.minimum(stop_keys[:-1], len(path.direction) - 1)
    starts = path.start[stop_keys]
    dirs = path.direction[first_seg]
    rests = (timing.slope[stop_keys[1:]] <= 0.0).astype(float)
    frame_run = np.searchsorted(timing.times[stop_keys], time, side="right") - 1
    frame_run = np.clip(frame_run, 0, len(dirs) - 1).astype(np.int64)
    return starts, dirs, rests, frame_run


def pose_from_trajectory(rig: Rig, time: np.ndarray, x: np.ndarray, y: np.ndarray,
                         psi: np.ndarray, speed: np.ndarray, steer: np.ndarray,
                         terrain: object | None = None, name: str | None = None) -> Motion:
    """Ground, secondary and wheel stages for a given zero-plane trajectory (F,).

    For live driving: the trajectory comes from a driven vehicle instead of keys.
    """
    time = np.asarray(time, dtype=float)
    fps = 1.0 / float(np.median(np.diff(time))) if len(time) > 1 else 24.0
    arrays = RigArrays.from_rigs([rig])
    rows = [np.asarray(a, dtype=float)[None] for a in (x, y, psi, speed, steer)]
    pose = _pose([rig], arrays, time, *rows, terrain)
    xy = np.stack([rows[0][0], rows[1][0]], axis=1)
    return _motion(name or rig.name, fps, time, pose, 0, xy, rows[2][0],
                   np.zeros(len(time), dtype=np.int64), [])


def _pose(rigs: list[Rig], arrays: RigArrays, time: np.ndarray, x: np.ndarray, y: np.ndarray,
          psi: np.ndarray, speed: np.ndarray, steer: np.ndarray, terrain: object | None) -> dict:
    """Stages 5-7 for (V, F) zero-rig arrays."""
    dt = float(time[1] - time[0]) if len(time) > 1 else 1.0 / 24.0
    ground = ground_stage(arrays, x, y, psi, terrain)
    curvature = np.tan(steer) / arrays.wheelbase[:, None]
    # Backward differences keep every stage causal: a frame never sees the future.
    accel = np.concatenate([np.zeros((len(rigs), 1)), np.diff(speed, axis=1) / dt], axis=1)
    lateral = speed**2 * curvature
    angles = secondary_angles(rigs, accel, lateral, dt)  # (V, F, 3) pitch, roll, yaw
    chassis = compose(ground.rotation, ground.position)
    pivot = np.stack([np.zeros_like(arrays.wheelbase), arrays.wheelbase / 2, arrays.ride_height], 1)
    sec_rot = rot_z(angles[..., 2]) @ rot_x(angles[..., 0]) @ rot_y(angles[..., 1])
    sec_pos = pivot[:, None, :] - np.einsum("vfij,vj->vfi", sec_rot, pivot)
    body = chassis @ compose(sec_rot, sec_pos)
    wheel_steer = ackermann(arrays, steer)
    steer_rot = ground.rotation[:, :, None] @ rot_z(wheel_steer)  # (V, F, 4, 3, 3)
    rolling = steer_rot[..., :, 1]
    wheel_spin = spin(arrays, ground.wheel_center, rolling)
    wheel_rot = steer_rot @ rot_x(-wheel_spin)
    wheels = compose(wheel_rot, ground.wheel_center)
    return {
        "chassis": chassis, "body": body, "wheels": wheels, "heading": psi, "speed": speed,
        "accel": accel, "curvature": curvature, "steer": steer, "wheel_steer": wheel_steer,
        "wheel_spin": wheel_spin, "suspension": ground.suspension, "secondary": angles,
        "zero_xy": np.stack([x, y], axis=-1), "contact": ground.contact,
        "off_terrain": ground.off_terrain, "wheel_rest": arrays.wheel_rest,
    }


def _motion(name: str, fps: float, time: np.ndarray, pose: dict, i: int, intent_xy: np.ndarray,
            intent_heading: np.ndarray, flags: np.ndarray, report: list[KeyReport]) -> Motion:
    return Motion(
        name=name, fps=fps, time=time, intent_xy=intent_xy, intent_heading=intent_heading,
        limit_flags=flags, key_report=report, **{k: a[i] for k, a in pose.items()},
    )


def _key_report(keys: Keys, intent, time: np.ndarray, progress: np.ndarray, x: np.ndarray,
                y: np.ndarray) -> list[KeyReport]:
    """When the zero rig reached each key's place along the path, and how close it passed.

    Reached: within ``REACHED`` of the key's travel distance. Miss: the closest approach of
    the zero rig's polyline to the key within half a second of reaching it.
    """
    reached = np.maximum.accumulate(progress)
    dist = intent.timing.distance
    window = max(1, int(round(0.5 / (time[1] - time[0])))) if len(time) > 1 else 1
    xy = np.stack([x, y], axis=1)
    report = []
    for i, key in enumerate(keys):
        j = int(np.searchsorted(reached, dist[min(i, len(dist) - 1)] - REACHED, side="left"))
        if j >= len(time):
            report.append(KeyReport(i, key.t, float("inf"), _closest(xy[-window:], key)))
            continue
        if j > 0 and reached[j] > reached[j - 1]:
            frac = (dist[i] - REACHED - reached[j - 1]) / (reached[j] - reached[j - 1])
            t_hit = time[j - 1] + frac * (time[j] - time[j - 1])
        else:
            t_hit = time[j]
        lateness = max(0.0, float(t_hit - key.t))
        near = xy[max(0, j - window): j + window + 1]
        report.append(KeyReport(i, key.t, lateness, _closest(near, key)))
    return report


def _closest(polyline: np.ndarray, key: DriverKey) -> float:
    """Distance from a key's position to a polyline (N, 2)."""
    p = np.array([key.x, key.y])
    if len(polyline) == 1:
        return float(np.linalg.norm(polyline[0] - p))
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-18), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))
