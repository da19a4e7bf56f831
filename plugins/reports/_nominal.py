"""The design layout section: every design seam of the recipe's nominal file accounted for.

Reads ``result["nominal"]`` as the run wrote it (``gluekit.result.NominalInfo`` where the
model has it): ``seams[{id, found_ids, coverage, deviation_mean_mm, deviation_max_mm,
verdict, s_mm, points, deviation_along_mm, …}]``, ``missing``, ``unexpected`` and, when
given, ``reasons``, the placement (``registration``, ``registration_rms_mm``) and the
limits (``match_mm``, ``min_coverage``, ``max_deviation_mm``). Keys the result lacks are
shown as "—"; a result without ``nominal`` (or with ``None``) gives no section. The
table lists the design seams that hold the scan first (missing, partly found, off their
place), in red. ``design_seams`` gives the placed design seams to the 3-D view and to
the deviation-along-seam plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gluekit.api import arc_length_mm

from ._analysis import FloatArray
from ._html import esc, num, table

#: Verdicts that hold the scan, and how each reads on the page.
VERDICT_TEXT = {
    "found": ("ok", "found"),
    "partial": ("ko", "partly found"),
    "missing": ("ko", "missing"),
    "deviates": ("ko", "off its design place"),
    "unplaced": ("muted", "not placed: nothing measured"),
}


#: Table order: what holds the scan first.
VERDICT_ORDER = {"missing": 0, "partial": 1, "deviates": 2, "unplaced": 3, "found": 4}


@dataclass(frozen=True)
class DesignSeam:
    """One design seam as the run placed it (``nominal.seams[]``).

    points : (M, 3) scan frame, mm (the result's ``placed_frame``; the file's part-frame
        coordinates mapped by ``tracker_from_part``). s_mm : (M,) arc length along it.
    deviation_mm : (M,) the found seam's distance from it, NaN where nothing covers it.
    verdict : the run's (``found``, ``partial``, ``missing``, ``deviates``, ``unplaced``).
    """

    id: str
    points: FloatArray
    s_mm: FloatArray
    deviation_mm: FloatArray
    verdict: str

    @property
    def covered(self) -> np.ndarray:
        """(M,) bool: a found seam lies on it there."""
        return np.isfinite(self.deviation_mm)

    @property
    def holds(self) -> bool:
        """It holds the scan (not found well enough, or off its design place)."""
        return self.verdict in ("missing", "partial", "deviates")


def _floats(values: Any, n: int) -> FloatArray:
    out = np.full(n, np.nan)
    for k, v in enumerate(list(values or [])[:n]):
        out[k] = _float(v)
    return out


def design_seams(result: dict[str, Any]) -> list[DesignSeam]:
    """The placed design seams of ``result["nominal"]`` (none when it has no placement).

    Seams with fewer than two placed points (``unplaced``: the placement was refused)
    are left out; they are in the table.
    """
    nom = result.get("nominal")
    if not isinstance(nom, dict) or nom.get("placed_frame", "scan") != "scan":
        return []
    out = []
    for s in nom.get("seams") or []:
        if not isinstance(s, dict):
            continue
        try:
            pts = np.asarray(s.get("points") or [], dtype=float).reshape(-1, 3)
        except ValueError:
            continue
        keep = np.all(np.isfinite(pts), axis=1)
        if keep.sum() < 2:
            continue
        s_mm = _floats(s.get("s_mm"), len(pts))
        if not np.isfinite(s_mm).all():  # stations not given: arc length of the points
            s_mm = arc_length_mm(pts)
        dev = _floats(s.get("deviation_along_mm"), len(pts))
        out.append(
            DesignSeam(str(s.get("id")), pts[keep], s_mm[keep], dev[keep], str(s.get("verdict")))
        )
    return out


def _float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _pct(v: Any) -> str:
    x = _float(v)
    return f"{100.0 * x:.0f} %" if math.isfinite(x) else "—"


def _limits(nom: dict[str, Any]) -> str:
    """One sentence: how the design was placed and what a seam must meet."""
    parts = []
    reg = nom.get("registration")
    if reg:
        how = "the given placement" if reg == "given" else "registration on the found seams"
        rms = _float(nom.get("registration_rms_mm"))
        parts.append(
            f"Placed by {how}" + (f" (RMS {rms:.2f} mm)" if math.isfinite(rms) else "") + "."
        )
    cov, dev, match = (_float(nom.get(k)) for k in ("min_coverage", "max_deviation_mm", "match_mm"))
    need = []
    if math.isfinite(cov):
        need.append(f"at least {100.0 * cov:.0f} % of its length found")
    if math.isfinite(match):
        need.append(f"within {match:g} mm")
    if math.isfinite(dev):
        need.append(f"no point farther than {dev:g} mm from its design place")
    if need:
        parts.append("Each design seam needs " + ", ".join(need) + ".")
    return f'<p id="nominal-rule">{esc(" ".join(parts))}</p>' if parts else ""


def _row(s: dict[str, Any], nom: dict[str, Any]) -> tuple[list[str], str]:
    cls, word = VERDICT_TEXT.get(str(s.get("verdict")), ("muted", str(s.get("verdict") or "?")))
    cov = _float(s.get("coverage"))
    low = math.isfinite(cov) and cov < _float(nom.get("min_coverage"))
    dmax = _float(s.get("deviation_max_mm"))
    far = math.isfinite(dmax) and dmax > _float(nom.get("max_deviation_mm"))
    found = ", ".join(str(i) for i in s.get("found_ids") or []) or "—"
    return (
        [
            f'<span class="sid">{esc(s.get("id"))}</span>',
            esc(found),
            num(s.get("length_mm"), 0),
            f'<span class="{"ko" if low else ""}">{esc(_pct(cov))}</span>',
            num(s.get("deviation_mean_mm"), 2),
            f'<span class="{"ko" if far else ""}">{num(dmax, 2)}</span>',
            f'<b class="{cls}" data-verdict="{esc(s.get("verdict"))}">{esc(word)}</b>',
        ],
        "" if cls != "ko" else "bad",
    )


def nominal_section(result: dict[str, Any]) -> str:
    """The section body ("" when the result has no design comparison)."""
    nom = result.get("nominal")
    if not isinstance(nom, dict):
        return ""
    seams = [s for s in nom.get("seams") or [] if isinstance(s, dict)]
    counts: dict[str, int] = {}
    for s in seams:
        counts[str(s.get("verdict"))] = counts.get(str(s.get("verdict")), 0) + 1
    tally = ", ".join(f"{n} {VERDICT_TEXT.get(v, ('', v))[1]}" for v, n in counts.items())
    out = f'<p id="nominal-summary"><b>{len(seams)} design seam(s)</b>: {esc(tally or "none")}.'
    out += "</p>" + _limits(nom)
    why = [str(r) for r in nom.get("reasons") or [] if str(r)]
    if why:
        out += '<ul class="reasons" id="nominal-reasons">'
        out += "".join(f"<li>{esc(r)}</li>" for r in why) + "</ul>"
    ordered = sorted(seams, key=lambda s: VERDICT_ORDER.get(str(s.get("verdict")), 3))
    rows = [_row(s, nom) for s in ordered]
    cov, dev = _float(nom.get("min_coverage")), _float(nom.get("max_deviation_mm"))
    found_h = f"found (≥ {100.0 * cov:.0f} %)" if math.isfinite(cov) else "found"
    max_h = f"max off mm (≤ {dev:g})" if math.isfinite(dev) else "max off mm (no limit)"
    heads = ["design seam", "found as", "length mm", found_h, "mean off mm", max_h, ""]
    out += table(heads, [r for r, _ in rows], "nominal", [c for _, c in rows])
    for key, text in (
        ("missing", "Design seams not found well enough"),
        ("unexpected", "Found seams on no design seam"),
    ):
        ids = [str(i) for i in nom.get(key) or []]
        if ids:
            out += f'<p id="nominal-{key}"><b>{text}:</b> {esc(", ".join(ids))}</p>'
    return out
