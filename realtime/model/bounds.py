"""The sizes and magnitudes the tool accepts, checked before anything is allocated.

A file (or an API caller) may ask for anything: a take of a million seconds, an fps of a
million, a key at 1e300 m, a 20000x20000 height image. Each limit here is generous for
real shots and small enough that the arrays it implies fit in memory and stay finite in
double precision; every loader and the solver check them and fail with a clear message.
"""

from __future__ import annotations

MAX_FPS = 1000.0  # frames per second
MAX_FRAMES = 250_000  # frames in one solve (about 2.9 h at 24 fps)
MAX_KEY_TIME = 86_400.0  # s: the latest key time (a day)
MIN_KEY_GAP = 1e-3  # s between consecutive keys
KEY_GAP_ROUNDING = 1e-9  # s: a gap this much short of MIN_KEY_GAP is rounding, not an error
MAX_KEYS = 100_000  # keys per track
MAX_TRACKS = 1_000  # tracks per take
MAX_COORD = 1e6  # m: |x|, |y| of a key, terrain extent (1000 km: float64 keeps 0.1 nm)
MAX_SPEED_KMH = 2_000.0  # a pinned key speed
MIN_MOVING_SPEED = 1e-3  # m/s: a pinned speed below this is a stop
MAX_HANDLE = 1e5  # m: a Bezier handle length
MIN_EASE, MAX_EASE = 0.01, 1.0  # a key's ease in / out: its timing handle's share of the gap
DEFAULT_EASE = 1.0 / 3.0  # the plain timing curve (a cubic Hermite segment)
MAX_RIG_SIZE = 100.0  # m: any rig dimension (wheelbase, track, wheel radius, ...)
MAX_HEIGHT = 1e5  # m: |terrain height|
MAX_TEXT_BYTES = 64 * 1024 * 1024  # a TOML, JSON, CSV or GPX file
MAX_BINARY_BYTES = 1024 * 1024 * 1024  # a terrain array or model file
MAX_GRID_SIDE = 16_384  # samples along one side of a heightfield
MAX_GRID_SAMPLES = 4096 * 4096 * 2  # samples in a heightfield (about 33 M)
MAX_NESTING = 64  # nesting depth of tables and lists in a parsed file


def frame_limit_problem(fps: float, seconds: float) -> str | None:
    """Why ``seconds`` at ``fps`` is too many frames, or ``None`` when it is fine."""
    frames = fps * seconds
    if frames > MAX_FRAMES:
        return (f"{seconds:g} s at {fps:g} fps is {frames:.3g} frames; at most {MAX_FRAMES} "
                "frames are solved at once (shorten the take or lower the fps)")
    return None
