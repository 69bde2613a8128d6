"""The procedural solver: driver keys -> motion, for one vehicle or many at once.

Pipeline (DESIGN "The solver pipeline"): intent path and timing (Bezier rig) -> limits
(zero rig) -> ground (GD rig) -> secondary motion -> wheels. Pure functions of
(rig, keys, terrain); no clock is read and nothing touches GL.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from realtime.errors import InputError, SolveError
from realtime.model.bounds import MAX_FPS, MAX_FRAMES, frame_limit_problem
from realtime.model.conventions import KMH
from realtime.model.motion import KeyReport, Motion
from realtime.model.rig import Rig
from realtime.model.take import DriverKey
from realtime.solver.assemble import assemble
from realtime.solver.ground import ground_stage
from realtime.solver.intent import IntentBlock, check_keys, intent_block
from realtime.solver.layout import I_HEADING, I_X, I_Y, ZERO_ROWS
from realtime.solver.limits import integrate_zero_rig, limit_rows
from realtime.solver.preview import reference_table
from realtime.solver.report import key_report_kernel
from realtime.solver.rigarrays import RigArrays
from realtime.solver.secondary import secondary_angles
from realtime.solver.wheels import ackermann

__all__ = ["Motion", "pose_from_state", "pose_from_trajectory", "settle_report", "solve",
           "solve_many"]

Keys = Sequence[DriverKey]
COAST_DECEL = 3.0  # m/s^2: a track that ends moving rolls to a stop this gently
SETTLE_CAP = 30.0  # s after the latest key: the default range ends here at the latest


def frame_count_for(keys_list: Sequence[Keys], fps: float) -> int:
    """Frames 0..N-1 that cover every key of every track."""
    last = max((keys[-1].t for keys in keys_list if len(keys)), default=0.0)
    return int(np.floor(last * fps + 1e-9)) + 1


def check_fps(fps: float) -> float:
    """``fps`` if it is a usable frame rate (finite, positive, at most MAX_FPS)."""
    if not isinstance(fps, int | float) or not 0 < fps <= MAX_FPS:  # NaN fails too
        raise InputError(f"fps must lie in (0, {MAX_FPS:g}], got {fps}")
    return float(fps)


def solve(rig: Rig, keys: Keys, terrain: object | None = None, fps: float = 24.0,
          frames: int | None = None) -> Motion:
    """Solve one vehicle: frames 0..frames-1 at ``fps`` (default: see :func:`solve_many`)."""
    return solve_many([rig], [keys], terrain=terrain, fps=fps, frames=frames)[0]


def solve_many(rigs: Sequence[Rig], keys_list: Sequence[Keys], terrain: object | None = None,
               fps: float = 24.0, frames: int | None = None,
               names: Sequence[str] | None = None) -> list[Motion]:
    """Solve every vehicle on one shared timeline.

    Default ``frames``: up to the latest key, and on until every vehicle has come to rest
    at its last key (a late vehicle is never cut off mid-manoeuvre), at most
    ``SETTLE_CAP`` seconds after the latest key (:func:`settle_report` says which).
    Vehicles hold their first key's pose before it and their last key's after it.
    """
    if len(rigs) != len(keys_list):
        raise ValueError(f"{len(rigs)} rigs but {len(keys_list)} key lists")
    if not rigs:
        return []
    check_fps(fps)
    if frames is not None and not 1 <= int(frames) <= MAX_FRAMES:
        raise InputError(f"frames must lie in [1, {MAX_FRAMES}], got {frames}")
    names = list(names) if names is not None else [r.name for r in rigs]
    for v, keys in enumerate(keys_list):
        check_keys(keys, repr(names[v]))
    if frames is None:
        too_long = frame_limit_problem(fps, max(k[-1].t for k in keys_list if len(k)))
        if too_long:
            raise InputError(too_long)
    arrays = RigArrays.from_rigs(list(rigs))
    limits = limit_rows(arrays.wheelbase, arrays.max_speed, arrays.max_steer,
                        arrays.max_steer_rate, arrays.max_accel, arrays.max_brake)
    if frames is None:
        count = frame_count_for(keys_list, fps)
        time, block, out, flags, settled = _zero_rig(keys_list, arrays, limits, fps, count)
        if settled.max() >= count:  # someone is still on the way: run on, then trim
            cap = count + int(np.ceil(SETTLE_CAP * fps))
            time, block, out, flags, settled = _zero_rig(keys_list, arrays, limits, fps, cap)
            end = min(int(settled.max()) + 1, cap)
            time, out, flags = time[:end], out[..., :end], flags[:, :end]
            block = _cut(block, end)
    else:
        time, block, out, flags, settled = _zero_rig(keys_list, arrays, limits, fps, int(frames))
    v = len(rigs)
    x, y, psi, speed, steer, progress = (out[:, i] for i in range(6))
    pose = _pose(list(rigs), arrays, time, x, y, psi, speed, steer, terrain)
    lateness, miss = key_report_kernel(time, progress, x, y, block.key_distance, block.keys,
                                       block.key_input_count)
    motions = []
    for i in range(v):
        report = [KeyReport(k, key.t, float(lateness[i, k]), float(miss[i, k]))
                  for k, key in enumerate(keys_list[i])]
        intent_xy = block.frames[i, I_X:I_Y + 1].T
        motions.append(_motion(names[i], fps, time, pose, i, intent_xy,
                               block.frames[i, I_HEADING], flags[i], report))
    # A sum is non-finite if any term is (or, harmlessly, if it overflows): one pass over
    # the batch, then per vehicle only to name the culprit.
    if not all(np.isfinite(np.sum(pose[name])) for name in FINITE_FIELDS):
        for m in motions:
            check_finite(m)
    return motions


FINITE_FIELDS = ("chassis", "body", "wheels", "heading", "speed", "accel", "curvature", "steer",
                 "wheel_steer", "wheel_spin", "suspension", "secondary", "zero_xy", "contact")


def check_finite(motion: Motion) -> None:
    """The last guard of "never NaN": a non-finite value anywhere in the result is an error
    naming the vehicle, the channel and the first frame, never a silent exit code 0."""
    for name in FINITE_FIELDS:
        values = getattr(motion, name)
        bad = ~np.isfinite(values.reshape(len(values), -1)).all(axis=1)
        if bad.any():
            frame = int(np.argmax(bad))
            raise SolveError(f"{motion.name}: the solve gave non-finite {name} from frame "
                             f"{frame} ({motion.time[frame]:.3f} s); please report this scene")


def settle_report(motions: Sequence[Motion], keys_list: Sequence[Keys]) -> list[str]:
    """Lines about vehicles that ran past the latest key to come to rest, or were still
    moving when the range ended (the cap, or an explicit range)."""
    if not motions:
        return []
    last_key = max(keys[-1].t for keys in keys_list)
    lines = []
    for m in motions:
        if abs(m.speed[-1]) > 1e-9:
            lines.append(f"{m.name}: still moving at {abs(m.speed[-1]) / KMH:.1f} km/h when the "
                         f"range ends ({m.time[-1]:.2f} s)")
            continue
        moving = np.flatnonzero(np.abs(m.speed) > 1e-9)
        rest = m.time[moving[-1] + 1] if len(moving) and moving[-1] + 1 < len(m.time) else 0.0
        if rest > last_key + 0.5 / m.fps:
            lines.append(f"{m.name}: comes to rest at {rest:.2f} s, {rest - last_key:.2f} s "
                         "after the last key")
    return lines


def _zero_rig(keys_list: Sequence[Keys], arrays: RigArrays, limits: np.ndarray, fps: float,
              frames: int) -> tuple:
    time = np.arange(frames) / fps
    dt = 1.0 / fps
    block = intent_block(keys_list, time, np.minimum(COAST_DECEL, arrays.max_brake))
    v = len(keys_list)
    out = np.zeros((v, ZERO_ROWS, frames))
    flags = np.zeros((v, frames), dtype=np.int64)
    settled = np.zeros(v, dtype=np.int64)
    reference = reference_table(block, limits, dt)
    integrate_zero_rig(dt, block.frames, reference, block.table_count, block.run_start,
                       block.run_direction, block.run_rests, limits, out, flags, settled)
    return time, block, out, flags, settled


def _cut(block: IntentBlock, frames: int) -> IntentBlock:
    return replace(block, frames=block.frames[..., :frames])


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


def pose_from_state(rig: Rig, arrays: RigArrays, time: float, x: float, y: float, psi: float,
                    speed: float, steer: float, accel: float, angles: np.ndarray,
                    terrain: object | None = None, name: str | None = None) -> Motion:
    """Ground and wheel stages for one zero-plane state whose secondary angles (3,) are
    already known (a live vehicle carries its springs from step to step): one frame."""
    rows = [np.array([[v]], dtype=float) for v in (x, y, psi, speed, steer)]
    t = np.array([float(time)])
    pose = _pose([rig], arrays, t, *rows, terrain, accel=np.array([[float(accel)]]),
                 angles=np.asarray(angles, dtype=float).reshape(1, 1, 3))
    xy = np.array([[float(x), float(y)]])
    return _motion(name or rig.name, 24.0, t, pose, 0, xy, rows[2][0],
                   np.zeros(1, dtype=np.int64), [])


def _pose(rigs: list[Rig], arrays: RigArrays, time: np.ndarray, x: np.ndarray, y: np.ndarray,
          psi: np.ndarray, speed: np.ndarray, steer: np.ndarray, terrain: object | None,
          accel: np.ndarray | None = None, angles: np.ndarray | None = None) -> dict:
    """Stages 5-7 for (V, F) zero-rig arrays (secondary angles computed unless given)."""
    dt = float(time[1] - time[0]) if len(time) > 1 else 1.0 / 24.0
    wheel_steer = ackermann(arrays, steer)
    ground = ground_stage(arrays, x, y, psi, terrain, wheel_yaw=wheel_steer)
    curvature = np.tan(steer) / arrays.wheelbase[:, None]
    if accel is None:
        # Backward differences keep every stage causal: a frame never sees the future.
        accel = np.concatenate([np.zeros((len(rigs), 1)), np.diff(speed, axis=1) / dt], axis=1)
    if angles is None:
        lateral = speed**2 * curvature
        angles = secondary_angles(rigs, accel, lateral, dt)  # (V, F, 3) pitch, roll, yaw
    pivot = np.stack([np.zeros_like(arrays.wheelbase), arrays.wheelbase / 2, arrays.ride_height], 1)
    chassis, body, wheels, wheel_spin = assemble(
        np.ascontiguousarray(ground.rotation), np.ascontiguousarray(ground.position),
        np.ascontiguousarray(angles), pivot, np.ascontiguousarray(wheel_steer),
        np.ascontiguousarray(ground.wheel_center), arrays.wheel_radius)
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
