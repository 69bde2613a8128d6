"""Reading wheel roles from node names: ``Wheel_FL``, ``tire.front.left``, ``RimRR``, ...

A name marks a wheel when a word says wheel/tire/tyre/rim/hub (and not steering wheel,
spare wheel or wheel arch); its position comes from words (front/rear/back, left/right)
or two-letter codes (FL, FR, RL, RR, LF, RF, LR, ...). Single letters are read in order:
the first ``r`` is "rear" when a side letter follows, otherwise "right".
"""

from __future__ import annotations

import re

# Long words match inside a name ("FrontWheels"); short ones only as whole words ("trim"
# and "radiator" are not wheels).
WHEEL_WORDS = ("wheel", "tire", "tyre", "reifen")
WHEEL_TOKENS = ("rim", "rims", "hub", "hubs", "whl", "spoke", "spokes", "rad", "tread")
NOT_WHEEL = ("steer", "spare", "arch", "well", "house", "fender", "mudguard", "flap",
             "guard", "liner", "brake", "caliper", "disc")
AXLE_WORDS = {"front": "F", "frnt": "F", "frt": "F", "rear": "R", "back": "R", "bk": "R"}
SIDE_WORDS = {"left": "L", "lft": "L", "lt": "L", "right": "R", "rgt": "R", "rt": "R"}
CODES = {"fl": "FL", "lf": "FL", "fr": "FR", "rf": "FR", "rl": "RL", "lr": "RL",
         "bl": "RL", "lb": "RL", "rr": "RR", "br": "RR", "rb": "RR"}


def tokens(name: str) -> list[str]:
    """Lower-case words of a node name, split at punctuation, digits and camelCase."""
    parts = re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", name)
    return [p.lower() for p in parts]


def is_wheel_name(name: str) -> bool:
    low = name.lower()
    if any(word in low for word in NOT_WHEEL):
        return False
    return any(word in low for word in WHEEL_WORDS) or any(
        tok in WHEEL_TOKENS for tok in tokens(name))


def wheel_position(name: str) -> str | None:
    """FL/FR/RL/RR read from a name, or ``None`` when it does not say."""
    axle = side = None
    singles: list[str] = []
    for tok in tokens(name):
        if tok in AXLE_WORDS:
            axle = axle or AXLE_WORDS[tok]
        elif tok in SIDE_WORDS:
            side = side or SIDE_WORDS[tok]
        elif tok in CODES:
            code = CODES[tok]
            axle, side = axle or code[0], side or code[1]
        elif tok in ("f", "b", "l", "r"):
            singles.append(tok)
    for i, tok in enumerate(singles):
        if tok == "f":
            axle = axle or "F"
        elif tok == "b":
            axle = axle or "R"
        elif tok == "l":
            side = side or "L"
        elif axle is None and (side is not None or "l" in singles[i + 1:]
                               or "r" in singles[i + 1:]):
            axle = "R"
        else:
            side = side or "R"
    if axle and side:
        return axle + side
    return None


def classify(path: tuple[str, ...]) -> tuple[bool, str | None]:
    """(is a wheel part, position) from a node and its ancestors' names, nearest first."""
    wheel = False
    position = None
    for name in reversed(path):
        low = name.lower()
        if any(word in low for word in NOT_WHEEL):
            return False, None
        wheel = wheel or is_wheel_name(name)
        position = position or wheel_position(name)
    return wheel, position if wheel else None
