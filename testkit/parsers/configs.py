"""Clean-room readings of the makers' arm-configuration notations (tests only).

Written from the makers' rules, not from the posts' code: each ``*_selects``
says whether a joint solution (controller degrees, (6,)) with the given
geometric posture is the one a configuration text selects.

posture: ``front`` — wrist centre in front of the J1 axis (x > 0 in the
frame that turns with J1); ``elbow_up`` — the forearm bent forward of the
stretched arm (wrist centre on the forward side of the J2–J3 line).
"""

from __future__ import annotations

import math
import re


def fanuc_selects(text: str, q: list[float], front: bool, elbow_up: bool) -> bool:
    """FANUC ``'F U T, t4, t5, t6'``: F when J5 ≥ 0 (wrist flipped), U/D elbow up/down,
    T/B wrist in front of / behind J1; turn t of J4, J5, J6: -180 + 360 t ≤ J < 180 + 360 t."""
    m = re.fullmatch(r"([NF]) ([UD]) ([TB]), (-?\d+), (-?\d+), (-?\d+)", text)
    assert m, text
    if (q[4] >= 0.0) != (m.group(1) == "F"):
        return False
    if elbow_up != (m.group(2) == "U") or front != (m.group(3) == "T"):
        return False
    return all(
        -180.0 + 360.0 * int(t) <= q[j] < 180.0 + 360.0 * int(t)
        for j, t in zip((3, 4, 5), m.groups()[3:], strict=True)
    )


def kuka_selects(text: str, q: list[float], front: bool, elbow_up: bool) -> bool:
    """KUKA ``S s,T t``: S bit 0 wrist root point in the overhead area (x < 0 in the A1
    frame), bit 1 A3 ≥ φ (the stretched arm's A3), bit 2 A5 in [-180°, 0°) ∪ [180°, 360°);
    T bit i: A(i+1) < 0°."""
    m = re.fullmatch(r"S (\d+),T (\d+)", text)
    assert m, text
    s, t = int(m.group(1)), int(m.group(2))
    a5_bit = -180.0 <= q[4] < 0.0 or 180.0 <= q[4] < 360.0
    if bool(s & 1) == front or bool(s & 2) != elbow_up or bool(s & 4) != a5_bit:
        return False
    return all(bool(t >> i & 1) == (q[i] < 0.0) for i in range(6))


def abb_selects(text: str, q: list[float], front: bool, elbow_up: bool) -> bool:
    """ABB confdata ``[cf1,cf4,cf6,cfx]``: quadrants floor(axis / 90°) of axes 1, 4, 6; cfx
    from ABB's table: 0 front/front/axis 5 ≥ 0, 1 ... negative, 2 behind the lower arm,
    4 behind axis 1 (bits 4, 2, 1)."""
    cf = [int(v) for v in text.strip("[]").split(",")]
    if [math.floor(q[j] / 90.0) for j in (0, 3, 5)] != cf[:3]:
        return False
    cfx = (0 if front else 4) + (0 if elbow_up else 2) + (1 if q[4] < 0.0 else 0)
    return cfx == cf[3]


SELECTS = {"fanuc_ls": fanuc_selects, "kuka_krl": kuka_selects, "abb_rapid": abb_selects}
