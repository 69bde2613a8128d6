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
from realtime.model.bounds import MAX_FPS, MAX_FRAMES, MIN_MOVING_SPEED, frame_limit_problem
from realtime.model.conventions import KMH
from realtime.model.motion import KeyReport, Motion
from realtime.model.rig import Rig
from realtime.model.take import DriverKey
from realtime.solver.assemble import assemble
from realtime.solver.ground import GroundPose, ground_stage
from realtime.solver.intent import IntentBlock
from realtime.solver.intentcache import checked, intent
from realtime.solver.layout import I_HEADING, I_X, I_Y
from realtime.solver.limits import limit_rows, range_margin
from realtime.solver.preview import reference_table
from realtime.solver.report import key_report_kernel
from realtime.solver.rigarrays import RigArrays
from realtime.solver.secondary import secondary_angles
from realtime.solver.wheels import ackermann
from realtime.solver.zerocache import key_digests, zero_rig

__all__ = ["Motion", "pose_from_state", "pose_from_trajectory", "settle_report", "solve",
           "solve_many"]

Keys = Sequence[DriverKey]
Previous = tuple[Rig, Motion]  # an earlier solve of a vehicle: its rig and its motion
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
               names: Sequence[str] | None = None,
               previous: Sequence[Previous | None] | None = None,
               ground_budget: int | None = None, playhead: int | None = None,
               only: Sequence[int] | None = None) -> list[Motion]:
    """Solve every vehicle on one shared timeline.

    Default ``frames``: up to the latest key, and on until every vehicle has come to rest
    at its last key (a late vehicle is never cut off mid-manoeuvre), at most
    ``SETTLE_CAP`` seconds after the latest key (:func:`settle_report` says which).
    Vehicles hold their first key's pose before it and their last key's after it.

    ``previous`` (per vehicle, or None): an earlier solve of the same vehicle on the same
    terrain, for an editor re-solving after an edit. Where its zero-rig pose is unchanged
    (within ``REUSE_TOLERANCE``) and the rig's wheels are the same, its ground answer
    stands and only the changed frames go through the ground stage (the costly one); every
    other stage runs in full, so the motion is a full solve's within the ground stage's own
    tolerance. ``ground_budget`` (with ``previous``) caps the frames each vehicle sends
    through the ground stage in this call: the rest keep the earlier answer for now and
    the motion's ``ground_pending`` says from which frame; solving again with that motion
    as ``previous`` goes on from there (in order, so the finished answer is the same).
    Frame ``playhead`` is solved in any case (from its provisional neighbours, within the
    ground's tolerance), so the frame on screen is right at once.

    ``only`` (vehicle indices): the motions wanted, in that order (default: every
    vehicle's). Every vehicle still shares the timeline (it runs on until each rests) and
    goes through the zero rig (remembered: a vehicle unchanged since its last solve costs
    a look-up), but only these go on through the ground and later stages; each motion is
    then the one a solve of every vehicle gives, bit for bit. ``previous`` is per vehicle
    of ``only``.
    """
    if len(rigs) != len(keys_list):
        raise ValueError(f"{len(rigs)} rigs but {len(keys_list)} key lists")
    if not rigs:
        return []
    check_fps(fps)
    if frames is not None and not 1 <= int(frames) <= MAX_FRAMES:
        raise InputError(f"frames must lie in [1, {MAX_FRAMES}], got {frames}")
    names = list(names) if names is not None else [r.name for r in rigs]
    picked = list(range(len(rigs))) if only is None else _picked(only, len(rigs))
    if not picked:
        return []
    for v, keys in enumerate(keys_list):
        checked(keys, repr(names[v]))
    if frames is None:
        too_long = frame_limit_problem(fps, max(k[-1].t for k in keys_list if len(k)))
        if too_long:
            raise InputError(too_long)
    arrays = RigArrays.from_rigs(list(rigs))
    limits = limit_rows(arrays.wheelbase, arrays.max_speed, arrays.max_steer,
                        arrays.max_steer_rate, arrays.max_accel, arrays.max_brake)
    # The zero rig runs over the default range and a margin past it (or the range asked,
    # if longer), on until every vehicle rests; a range asked for is then cut from that.
    # So a range is always a stretch of the same motion, whichever vehicles are solved
    # together: each vehicle's answer is the same over any range that long.
    base, margin = frame_count_for(keys_list, fps), range_margin(fps)
    settle = base + int(np.ceil(SETTLE_CAP * fps))  # the default range's last end
    count = max(base + margin, 0 if frames is None else int(frames))
    time, block, out, flags, settled = _zero_rig(keys_list, arrays, limits, fps, count,
                                                 max(count, settle + margin))
    end = min(int(settled.max()) + 1, settle, time.shape[0]) if frames is None else int(frames)
    if end < time.shape[0]:
        time, out, flags = time[:end], out[..., :end], flags[:, :end]
        block = _cut(block, end)
    rows: slice | np.ndarray = slice(None)
    solved = list(rigs)
    if only is not None:  # the later stages for the vehicles asked for alone
        rows = np.array(picked)
        solved = [rigs[i] for i in picked]
        arrays = RigArrays.from_rigs(solved)
    v = len(picked)
    # (rows of a copy, then a row each: strided views, as the whole batch's)
    x, y, psi, speed, steer, progress = (out[rows][:, i] for i in range(6))
    pending: list[int | None] = [None] * v

    def reuse(wheel_steer: np.ndarray) -> tuple[GroundPose, np.ndarray] | None:
        found = ground_reuse(previous, solved, arrays, x, y, psi, wheel_steer, fps,
                             ground_budget, playhead)
        if found is None:
            return None
        pending[:] = found[2]
        return found[0], found[1]

    pose, ground = _pose(solved, arrays, time, x, y, psi, speed, steer, terrain,
                         reuse=None if previous is None or terrain is None else reuse)
    lateness, miss = key_report_kernel(time, progress, x, y, block.key_distance[rows],
                                       block.keys[rows], block.key_input_count[rows])
    late, off = lateness.tolist(), miss.tolist()
    motions = [_motion(names[i], fps, time, pose, j, block.frames[i, I_X:I_Y + 1].T,
                       block.frames[i, I_HEADING], flags[i],
                       _key_report(keys_list[i], late[j], off[j]), pending[j])
               for j, i in enumerate(picked)]
    if not batch_finite(pose, ground):
        for m in motions:
            check_finite(m)
    return motions


def _picked(only: Sequence[int], count: int) -> list[int]:
    """``only`` of :func:`solve_many` checked: distinct indices of its ``count`` vehicles."""
    picked = [int(i) for i in only]
    if any(not 0 <= i < count for i in picked) or len(set(picked)) != len(picked):
        raise ValueError(f"only must name distinct vehicles of {count}, got {list(only)}")
    return picked


def _key_report(keys: Keys, late: list[float], off: list[float]) -> list[KeyReport]:
    """One vehicle's reports from its rows of :func:`key_report_kernel`'s answer (lists)."""
    return [KeyReport(k, key.t, late[k], off[k]) for k, key in enumerate(keys)]


FINITE_FIELDS = ("chassis", "body", "wheels", "heading", "speed", "accel", "curvature", "steer",
                 "wheel_steer", "wheel_spin", "suspension", "secondary", "zero_xy", "contact")
# The batch test reads the ground pose in place of the matrices assembled from it
# (chassis, body, wheels: products of its rotations and of sines and cosines of the finite
# angles in this list, plus its finite positions), which are finite wherever it is: a
# third of the bytes to read.
BATCH_FIELDS = tuple(name for name in FINITE_FIELDS if name not in ("chassis", "body", "wheels"))


def batch_finite(pose: dict, ground: GroundPose) -> bool:
    """Whether every value of a batch's pose (see :func:`_pose`) is finite. A sum is
    non-finite if any term is (or, harmlessly, if it overflows): one pass over the batch,
    then :func:`check_finite` per vehicle only to name the culprit."""
    sources = [pose[name] for name in BATCH_FIELDS]
    sources += [ground.rotation, ground.position, ground.wheel_center]
    return all(np.isfinite(np.sum(a)) for a in sources)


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


REUSE_TOLERANCE = 1e-9  # m and rad: a zero-rig pose this close keeps its ground answer


def ground_reuse(previous: Sequence[Previous | None], rigs: list[Rig], arrays: RigArrays,
                 x: np.ndarray, y: np.ndarray, psi: np.ndarray, wheel_steer: np.ndarray,
                 fps: float, budget: int | None = None, playhead: int | None = None,
                 ) -> tuple[GroundPose, np.ndarray, list[int | None]] | None:
    """The earlier solves' ground poses (V, F), the frames whose answer stands (the same
    frame rate and wheels (dimensions), a frame the earlier solve had, a zero-rig pose and
    wheel steer that have not moved, and a final answer there) and per vehicle the first
    frame left provisional by ``budget`` (see :func:`solve_many`). None where no earlier
    answer is of use."""
    if len(previous) != len(rigs):
        raise ValueError(f"{len(previous)} previous solves for {len(rigs)} vehicles")
    v, f = x.shape
    pending: list[int | None] = [None] * v
    usable = False
    keep = np.zeros((v, f), dtype=bool)
    position, rotation = np.zeros((v, f, 3)), np.zeros((v, f, 3, 3))
    centre, suspension = np.zeros((v, f, 4, 3)), np.zeros((v, f, 4))
    contact, off = np.zeros((v, f, 4, 3)), np.zeros((v, f, 4), dtype=bool)
    for i, earlier in enumerate(previous):
        if earlier is None:
            continue
        rig, m = earlier
        if m.fps != fps or rig.dimensions != rigs[i].dimensions:
            continue
        usable = True
        n = min(f, m.frame_count)  # a retimed last key lengthens or shortens the take
        moved = np.maximum.reduce([np.abs(m.zero_xy[:n, 0] - x[i, :n]),
                                   np.abs(m.zero_xy[:n, 1] - y[i, :n]),
                                   np.abs(m.heading[:n] - psi[i, :n]),
                                   np.abs(m.wheel_steer[:n] - wheel_steer[i, :n]).max(axis=1)])
        keep[i, :n] = moved <= REUSE_TOLERANCE  # NaN never stands
        if m.ground_pending is not None:
            keep[i, m.ground_pending:] = False
        if budget is not None:
            still = np.zeros(f, dtype=bool)  # posed exactly as the frame before (a hold)
            still[1:] = ((x[i, 1:] == x[i, :-1]) & (y[i, 1:] == y[i, :-1])
                         & (psi[i, 1:] == psi[i, :-1])
                         & (wheel_steer[i, 1:] == wheel_steer[i, :-1]).all(axis=1))
            pending[i] = _budget(keep[i], max(int(budget), 1), playhead, still)
        # Frames past the earlier solve's end hold its last answer until they are solved.
        frames = np.minimum(np.arange(f), n - 1)
        position[i], rotation[i] = m.chassis[frames, :3, 3], m.chassis[frames, :3, :3]
        centre[i], suspension[i] = m.wheels[frames, :, :3, 3], m.suspension[frames]
        contact[i], off[i] = m.contact[frames], m.off_terrain[frames]
    if not usable or not (keep.any() or any(p is not None for p in pending)):
        return None
    return GroundPose(position, rotation, centre, suspension, contact, off), keep, pending


def _budget(keep: np.ndarray, budget: int, playhead: int | None,
            still: np.ndarray) -> int | None:
    """Leave all but the first ``budget`` frames to solve (and the playhead's) for a later
    call, in ``keep`` (F,) in place; the first frame left, or None when none is. A playhead
    in a hold (``still``: posed as the frame before, which the ground copies) is solved
    from the hold's first frame."""
    todo = np.flatnonzero(~keep)
    if len(todo) <= budget:
        return None
    first = int(todo[budget])
    keep[first:] = True
    if playhead is not None and first <= playhead < len(keep) and playhead in todo:
        start = playhead
        while start > first and still[start]:
            start -= 1
        keep[start:playhead + 1] = False
    return first


def _zero_rig(keys_list: Sequence[Keys], arrays: RigArrays, limits: np.ndarray, fps: float,
              count: int, cap: int) -> tuple:
    """``(time, block, out, flags, settled)``: the zero rig of every vehicle over ``count``
    frames, or, where one has not come to rest by then, of every vehicle over ``cap``
    frames (the run-on).

    Every vehicle runs over the one range. (A vehicle's answer is the same over any range
    that reaches ``range_margin`` past its last key, as ``count`` does, unless a longer
    one sees more: a track rolling on past its last key at a pinned speed, or a refined
    window whose motion would come to rest only past the shorter range's end.)
    What does not depend on the range is computed once: the reference, and where a track's
    intent is still on the way at the range's last frame (its last key lies past it, or
    pins a speed there), the intent over the run-on's range (frame by frame, so its first
    ``count`` frames are the shorter range's). That vehicle (the last to come to rest) is then tried
    first, on its own: where it is still on the way at ``count``, as it nearly always is,
    everyone runs on without the pass over the shorter range; otherwise its answer is
    remembered for that pass (:mod:`realtime.solver.zerocache`).
    """
    dt = 1.0 / fps
    coast = np.minimum(COAST_DECEL, arrays.max_brake)
    ends = _intent_ends(keys_list, coast) * fps - (count - 1)  # frames past the range's last
    last = int(np.argmax(ends))
    long = intent(keys_list, np.arange(cap) / fps, coast) if ends[last] > 1e-6 else None
    block = long if long is not None else intent(keys_list, np.arange(count) / fps, coast)
    reference = reference_table(block, limits, dt)
    short = _cut(block, count)
    if long is None or _zero_rig_of(short, reference, limits, fps, coast, [last])[2][0] < count:
        out, flags, settled = _zero_rig_of(short, reference, limits, fps, coast)
        if settled.max() < count or cap <= count:
            return np.arange(count) / fps, short, out, flags, settled
    if long is None:
        long = intent(keys_list, np.arange(cap) / fps, coast)
    out, flags, settled = _zero_rig_of(long, reference, limits, fps, coast)
    return np.arange(cap) / fps, long, out, flags, settled


def _intent_ends(keys_list: Sequence[Keys], coast: np.ndarray) -> np.ndarray:
    """About when each track's intent comes to rest (V,), s: at its last key, or after
    rolling on from a pinned speed there at ``coast`` (an upper bound: see intent.py)."""
    ends = np.zeros(len(keys_list))
    for v, keys in enumerate(keys_list):
        if len(keys):
            speed = keys[-1].speed
            roll = speed / coast[v] if speed is not None and speed >= MIN_MOVING_SPEED else 0.0
            ends[v] = keys[-1].t + roll
    return ends


def _zero_rig_of(block: IntentBlock, reference: np.ndarray, limits: np.ndarray, fps: float,
                 coast: np.ndarray, pick: list[int] | None = None) -> tuple:
    """:func:`~realtime.solver.zerocache.zero_rig` over the block's frames, for the vehicles
    ``pick`` (default: all). The block (over ``arange(F) / fps``) and the reference are
    computed from the packed keys, ``coast`` and ``limits`` alone, so the cache hashes those
    (:func:`~realtime.solver.zerocache.key_digests`) instead of the arrays."""
    i = slice(None) if pick is None else pick
    digests = key_digests(block.keys[i], block.key_input_count[i], coast[i], fps,
                          block.frames.shape[2], limits[i])
    return zero_rig(1.0 / fps, block.frames[i], reference[i], block.table_count[i],
                    block.run_start[i], block.run_direction[i], block.run_rests[i], limits[i],
                    digests=digests)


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
    pose, _ = _pose([rig], arrays, time, *rows, terrain)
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
    pose, _ = _pose([rig], arrays, t, *rows, terrain, accel=np.array([[float(accel)]]),
                    angles=np.asarray(angles, dtype=float).reshape(1, 1, 3))
    xy = np.array([[float(x), float(y)]])
    return _motion(name or rig.name, 24.0, t, pose, 0, xy, rows[2][0],
                   np.zeros(1, dtype=np.int64), [])


def _pose(rigs: list[Rig], arrays: RigArrays, time: np.ndarray, x: np.ndarray, y: np.ndarray,
          psi: np.ndarray, speed: np.ndarray, steer: np.ndarray, terrain: object | None,
          accel: np.ndarray | None = None, angles: np.ndarray | None = None,
          reuse=None) -> tuple[dict, GroundPose]:
    """Stages 5-7 for (V, F) zero-rig arrays (secondary angles computed unless given;
    ``reuse(wheel_steer)`` gives the ground answers that stand, see :func:`ground_reuse`):
    the motions' per-frame fields (V, F, ...) by name, and the ground pose."""
    dt = float(time[1] - time[0]) if len(time) > 1 else 1.0 / 24.0
    wheel_steer = ackermann(arrays, steer)
    ground = ground_stage(arrays, x, y, psi, terrain, wheel_yaw=wheel_steer,
                          reuse=None if reuse is None else reuse(wheel_steer))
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
    }, ground


def _motion(name: str, fps: float, time: np.ndarray, pose: dict, i: int, intent_xy: np.ndarray,
            intent_heading: np.ndarray, flags: np.ndarray, report: list[KeyReport],
            ground_pending: int | None = None) -> Motion:
    return Motion(
        name=name, fps=fps, time=time, intent_xy=intent_xy, intent_heading=intent_heading,
        limit_flags=flags, key_report=report, ground_pending=ground_pending,
        **{k: a[i] for k, a in pose.items()},
    )
