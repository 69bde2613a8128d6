"""Named rows, columns and slots of every packed array the solver's kernels share.

The kernels pass struct-of-arrays blocks of floats; these names say what each index holds,
so no kernel indexes one by a bare number. They are plain integers: numba folds them into
the compiled code, so a name costs nothing over the number it stands for.
"""

from __future__ import annotations

# -- driver keys, packed per vehicle: (V, K, KEY_COLUMNS), SI units; NaN handle or speed
#    means automatic (solver/path.py, intent.py, report.py); NaN ease: the plain curve
K_T, K_X, K_Y, K_HEADING, K_TAN_IN, K_TAN_OUT, K_REVERSE, K_SPEED, K_EASE_IN, K_EASE_OUT = \
    range(10)
KEY_COLUMNS = 10

# -- the intent per frame: (V, FRAME_ROWS, F) (intent.py)
I_X, I_Y, I_HEADING, I_CURVATURE, I_SPEED, I_DISTANCE, I_DIRECTION, I_RUN = range(8)
FRAME_ROWS = 8

# -- the intent's distance table, the path at its table points: (V, TABLE_ROWS, N)
T_DISTANCE, T_X, T_Y, T_HEADING, T_CURVATURE, T_DIRECTION = range(6)
TABLE_ROWS = 6

# -- the zero rig's limits per vehicle: (V, LIMIT_COLUMNS), SI units, NO_LIMIT
#    (solver/kinematics.py) where none (solver/limits.py, preview.py, capture/keyfit.py)
L_WHEELBASE, L_MAX_SPEED, L_MAX_STEER, L_MAX_STEER_RATE, L_MAX_ACCEL, L_MAX_BRAKE = range(6)
LIMIT_COLUMNS = 6

# -- the zero rig per frame: (V, ZERO_ROWS, F); progress is the distance along the path
Z_X, Z_Y, Z_HEADING, Z_SPEED, Z_STEER, Z_PROGRESS = range(6)
ZERO_ROWS = 6

# -- the zero rig's reference, the path it follows off the intent: (V, REF_ROWS, N)
#    (solver/preview.py fills it, limits.py reads it): the intent's table (T_* rows, same
#    order) with the pose bent by the preview, plus its lateral offset from the intent,
#    its stretch (reference length per unit of intent distance) and the top speed at
#    which the steering rate can follow its curvature (braking included)
(R_DISTANCE, R_X, R_Y, R_HEADING, R_CURVATURE, R_DIRECTION, R_OFFSET, R_STRETCH,
 R_TOP_SPEED) = range(9)
REF_ROWS = 9

# -- one vehicle's running state in the zero rig: (ZS_SLOTS,) (solver/limits.py).
#    ZS_HINT: the reference table interval last looked up (lookups walk from it);
#    ZS_REF_*: the reference at the progress, as the last projection found it;
#    ZS_SHADOW: 1 while the car, having left the intent for a marginal steering excess
#    only, shadows the intent's feasible steering (0: it follows the reference);
#    ZS_GAP_*: on the intent, how far the car still is beside it (the fraction of a
#    millimetre it rejoined from, closed a little each frame rather than at once)
(ZS_X, ZS_Y, ZS_HEADING, ZS_SPEED, ZS_STEER, ZS_PROGRESS, ZS_DIRECTION, ZS_RUN, ZS_HINT,
 ZS_REF_X, ZS_REF_Y, ZS_REF_HEADING, ZS_REF_STRETCH, ZS_REF_TOP, ZS_SHADOW, ZS_GAP_X,
 ZS_GAP_Y) = range(17)
ZS_SLOTS = 17

# -- the refinement's state and controls per frame (solver/refine.py): the state
#    (Q_SLOTS,) with the speed as a magnitude along the step's gear (W_GEAR); the controls
#    (U_SLOTS,) are the speed's and the steering angle's change over one frame (control c
#    drives state slot Q_SPEED + c; the pose slots come first)
Q_X, Q_Y, Q_HEADING, Q_SPEED, Q_STEER = range(5)
Q_SLOTS = 5
U_ACCEL, U_RATE = range(2)
U_SLOTS = 2
# -- a refinement window's frames: (n + 1, W_SLOTS). The intent at matched time
#    (W_X, W_Y, W_HEADING); W_GEAR: the gear (+1, -1) of the step from this frame to
#    the next; W_TOP: the speed this frame may have at most (0 where the car must rest
#    there, and below the top speed on the way into such a rest: the braking envelope);
#    W_LAND_*: a pose the car must come within LAND_* of at this frame (a cusp key where
#    it rests), W_LAND_WEIGHT its weight (0: none)
W_X, W_Y, W_HEADING, W_GEAR, W_TOP, W_LAND_X, W_LAND_Y, W_LAND_HEADING, W_LAND_WEIGHT = range(9)
W_SLOTS = 9

# -- one wheel's contact ``best`` (B_*) and its candidate triangles ``cand`` (C_*) are
#    named beside the kernels that fill them, in terrain/footprint.py (the terrain layer
#    does not import the solver); listed here so that every layout reads in one place
from realtime.terrain.footprint import (  # noqa: E402
    B_ACROSS,
    B_ALONG,
    B_CONTACT_Z,
    B_HEIGHT,
    BEST_SLOTS,
    C_ACROSS,
    C_ALONG,
    C_BOUND,
    C_HEIGHT,
    C_SIDE,
    C_SLOPE_ACROSS,
    C_SLOPE_ALONG,
    CAND_COLUMNS,
)

__all__ = [
    "BEST_SLOTS", "B_ACROSS", "B_ALONG", "B_CONTACT_Z", "B_HEIGHT", "CAND_COLUMNS", "C_ACROSS",
    "C_ALONG", "C_BOUND", "C_HEIGHT", "C_SIDE", "C_SLOPE_ACROSS", "C_SLOPE_ALONG", "W_GEAR",
    "W_HEADING", "W_LAND_HEADING", "W_LAND_WEIGHT", "W_LAND_X", "W_LAND_Y", "W_SLOTS", "W_TOP",
    "W_X", "W_Y",
]

# -- the ground fixed point's per-frame scratch (solver/ground_kernels.py): one block of
#    SCRATCH_FLOATS, each slot a view of (start, size)
S_BEST = 0  # (4,) the wheel being settled: BEST_SLOTS
S_WHEEL_X = 4  # (4,) where each wheel stands this round
S_WHEEL_Y = 8  # (4,)
S_SUSPENSION = 12  # (4,) the fit's suspension offsets
S_FILL = 16  # (4,) scratch for the missing-wheel fill
S_POSITION = 20  # (3,) the fit's vehicle origin
S_ROTATION = 24  # (9,) the fit's chassis axes, 3 x 3
S_WANT = 36  # (12,) wanted wheel centres, 4 x 3
S_CENTRE = 48  # (12,) the fit's wheel centres, 4 x 3
S_FIT = 60  # (12,) scratch for the fit, 4 x 3
S_REST = 72  # (12,) the vehicle's wheel rest, 4 x 3
SCRATCH_FLOATS = 84
