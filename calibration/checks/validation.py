"""Validation statistics laid out like the paper's Tables 2, 3 and 4 (plain data + fixed-width text).

Differences follow the paper: delta = reference - estimate (degrees), pooled over the validation
trials; ``DiffStats`` holds mean, SD, RMS and n. Tables are ``Table(title, columns, rows)`` with rows
of ``(label, cells...)`` where cells are strings (rendered) and ``values`` keeps the numbers.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from handcal.calibration.glove.fit import sample_at
from handcal.calibration.vocabulary import NO_SD, NO_SD_ONE

# The paper's figures (degrees; lengths mm). Keys use the angle vocabulary of docs/angles.md.
PAPER_TABLE3 = {   # reference - inverse kinematics
    "thumb_cmc_fe": (-6.6, 7.4), "thumb_cmc_abad": (-12.4, 8.9), "thumb_mcp_fe": (-17.5, 1.3),
    "thumb_ip_fe": (0.6, 4.0),
    "index_mcp_abad": (3.4, 0.7), "index_mcp_fe": (2.4, 0.9), "index_pip_fe": (7.9, 4.7),
    "index_dip_fe": (6.7, 4.4),
    "middle_mcp_abad": (-0.8, 1.1), "middle_mcp_fe": (6.6, 0.9), "middle_pip_fe": (3.9, 1.4),
    "middle_dip_fe": (7.9, 8.2),
}
PAPER_TABLE4 = {   # reference - glove, glove calibrated with "reference" or "ik" angles
    "reference": {"index_middle_abad": (1.5, 1.7), "index_mcp_fe": (-1.5, 1.5), "index_pip_fe": (-0.6, 1.4),
                  "middle_mcp_fe": (-1.2, 1.6), "middle_pip_fe": (4.0, 3.56),
                  "thumb_cmc_fe": (0.8, 3.0), "thumb_cmc_abad": (2.4, 4.3), "thumb_ip_fe": (-1.7, 2.3)},
    "ik": {"index_middle_abad": (5.3, 2.2), "index_mcp_fe": (-1.1, 1.6), "index_pip_fe": (6.1, 5.13),
           "middle_mcp_fe": (4.5, 2.2), "middle_pip_fe": (6.7, 6.3)},
}
PAPER_TABLE2 = {   # (digit, segment): {"cor": (mean, sd), "markers": (mean, sd), "anthropometry": value}
    ("thumb", "metacarpal"): {"cor": (44.8, 1.1), "markers": (40.9, 2.4), "anthropometry": 51.2},
    ("thumb", "proximal"): {"cor": (35.0, 0.9), "markers": (36.3, 3.5), "anthropometry": 40.0},
    ("thumb", "distal"): {"cor": (24.5, 1.1), "markers": (23.4, 2.4), "anthropometry": 32.2},
    ("index", "proximal"): {"cor": (47.4, 0.7), "markers": (41.3, 0.9), "anthropometry": 45.5},
    ("index", "middle"): {"cor": (25.4, 0.6), "markers": (34.2, 0.4), "anthropometry": 26.0},
    ("index", "distal"): {"cor": (23.8, 0.1), "markers": (20.1, 0.2), "anthropometry": 23.0},
    ("middle", "proximal"): {"cor": (50.0, 0.5), "markers": (52.0, 0.9), "anthropometry": 42.0},
    ("middle", "middle"): {"cor": (30.8, 0.9), "markers": (31.3, 0.4), "anthropometry": 30.9},
    ("middle", "distal"): {"cor": (24.6, 0.1), "markers": (22.8, 0.4), "anthropometry": 25.9},
}


@dataclass(frozen=True)
class DiffStats:
    """Pooled differences (reference - estimate) of one angle, degrees."""

    mean_deg: float
    sd_deg: float
    rms_deg: float
    n: int

    def to_dict(self) -> dict:
        return {"mean_deg": self.mean_deg, "sd_deg": self.sd_deg, "rms_deg": self.rms_deg, "n": self.n}


def diff_stats(delta) -> DiffStats | None:
    """DiffStats of a 1-D array of differences (NaN ignored); None when nothing is finite."""
    d = np.asarray(delta, dtype=float).ravel()
    d = d[np.isfinite(d)]
    if d.size == 0:
        return None
    sd = float(d.std(ddof=1)) if d.size > 1 else 0.0
    return DiffStats(float(d.mean()), sd, float(np.sqrt(np.mean(d * d))), int(d.size))


def differences(estimate, reference, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """reference - estimate per common column, at the estimate's times (reference interpolated)."""
    est_cols, ref_cols = list(estimate.columns), list(reference.columns)
    cols = [c for c in (columns or est_cols) if c in est_cols and c in ref_cols]
    et, rt = np.asarray(estimate.time_s, float), np.asarray(reference.time_s, float)
    ev = np.asarray(estimate.values, float)
    rv = np.asarray(reference.values, float)
    same = et.shape == rt.shape and np.allclose(et, rt)
    out = {}
    for c in cols:
        ref = rv[:, ref_cols.index(c)]
        ref = ref if same else sample_at(rt, ref, et)
        out[c] = ref - ev[:, est_cols.index(c)]
    return out


def _pooled_stats(pooled: Mapping[str, list]) -> dict[str, DiffStats]:
    """{key: DiffStats of its concatenated differences}, keys without any finite difference left out."""
    out = {}
    for k, ds in pooled.items():
        s = diff_stats(np.concatenate(ds))
        if s is not None:
            out[k] = s
    return out


def compare(pairs: Sequence[tuple], columns: Sequence[str] | None = None) -> dict[str, DiffStats]:
    """Pooled DiffStats per column over [(estimate AngleTable, reference AngleTable), ...]."""
    pooled: dict[str, list] = {}
    for est, ref in pairs:
        for c, d in differences(est, ref, columns).items():
            pooled.setdefault(c, []).append(d)
    return _pooled_stats(pooled)


def glove_validation(calibration: dict, validation: Sequence[tuple]) -> dict[str, DiffStats]:
    """Per sensor DiffStats of reference - calibrated glove over [(trial, GloveData, AngleTable)].

    ``calibration`` is the calibration-file dict (``calibration_file``); the glove angles are put on
    the tracker clock with its lag before the reference is interpolated at them.
    """
    from handcal.calibration.glove.apply import glove_angles

    pooled: dict[str, list] = {}
    for name, glove, ref in validation:
        time_s, angles, _ = glove_angles(calibration, glove, source=name)
        ref_cols = list(ref.columns)
        for sensor, ang in angles.items():
            col = calibration["sensors"][sensor]["angle"]
            if col not in ref_cols:
                continue
            r = sample_at(ref.time_s, np.asarray(ref.values, float)[:, ref_cols.index(col)], time_s)
            pooled.setdefault(sensor, []).append(r - ang)
    return _pooled_stats(pooled)


def glove_dip_validation(calibration: dict, validation: Sequence[tuple]) -> dict[str, DiffStats]:
    """{"<finger>_dip_fe": DiffStats} of reference DIP - the DIP `apply` infers from the calibrated PIP (the
    subject's coupling), pooled over [(trial, GloveData, AngleTable)], on the tracker clock."""
    from handcal.calibration.glove.apply import apply_calibration

    pooled: dict[str, list] = {}
    for name, glove, ref in validation:
        table, _ = apply_calibration(calibration, glove, source=name)
        ref_cols = list(ref.columns)
        for col in table.columns:
            if col.endswith("_dip_fe") and col in ref_cols:
                r = sample_at(ref.time_s, np.asarray(ref.values, float)[:, ref_cols.index(col)], table.time_s)
                pooled.setdefault(col, []).append(r - table.column(col))
    return _pooled_stats(pooled)


# -- tables ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Table:
    """title; columns (labels, first is the row label's header); rows of rendered cells; values."""

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    values: tuple[tuple, ...] = ()       # per row: the numbers behind the cells (None when blank)

    def to_dict(self) -> dict:
        return {"title": self.title, "columns": list(self.columns), "rows": [list(r) for r in self.rows]}

    def render(self) -> str:
        return render_text(self)


def sd_text(sd, n: int | None = None) -> str:
    """A standard deviation as shown: one decimal, two below 0.05 ('0.02', never a computed '0.0'), '<0.01'
    below that, and NO_SD when it could not be computed (None or NaN); given the count n of the values it is of,
    NO_SD_ONE ('no SD (one validation sample)') for n <= 1 (a computed 0.0 of one value is no SD either)."""
    if n is not None and n <= 1:
        return NO_SD_ONE
    if sd is None or not np.isfinite(sd):
        return NO_SD
    return f"{sd:.1f}" if sd >= 0.05 else f"{sd:.2f}" if sd >= 0.005 else "<0.01"


def _pm(ms) -> str:
    return "" if ms is None else f"{ms[0]:+.1f} ± {ms[1]:.1f}"


def _stat_cells(st: DiffStats | None):
    if st is None:
        return ("", "", ""), (None, None, None)
    pm = f"{st.mean_deg:+.1f} ± {sd_text(st.sd_deg)}" if st.n > 1 and np.isfinite(st.sd_deg) else \
        f"{st.mean_deg:+.1f} ({NO_SD})"
    return (pm, f"{st.rms_deg:.1f}", str(st.n)), ((st.mean_deg, st.sd_deg), st.rms_deg, st.n)


def angle_label(column: str) -> str:
    """'index_mcp_fe' -> 'index MCP f-e'; 'index_middle_abad' -> 'index-middle ab-ad'."""
    parts = column.split("_")
    if len(parts) == 3 and parts[1] in ("middle", "ring", "little") and parts[2] == "abad":
        return f"{parts[0]}-{parts[1]} ab-ad"
    dof = {"fe": "f-e", "abad": "ab-ad"}.get(parts[-1], parts[-1])
    return f"{parts[0]} {' '.join(p.upper() for p in parts[1:-1])} {dof}"


def difference_table(title: str, stats: Mapping[str, DiffStats], paper: Mapping[str, tuple] | None = None,
                     columns: Sequence[str] | None = None) -> Table:
    """One row per angle: ours mean ± SD, RMS, n, and the paper's mean ± SD beside it."""
    cols = list(columns) if columns is not None else list(stats)
    if paper:
        cols += [c for c in paper if c not in cols and columns is None]
    rows, vals = [], []
    for c in cols:
        cells, v = _stat_cells(stats.get(c))
        p = (paper or {}).get(c)
        rows.append((angle_label(c),) + cells + (_pm(p),))
        vals.append(v + (p,))
    return Table(title, ("angle", "ours Δ mean ± SD (°)", "RMS (°)", "n", "paper Δ mean ± SD (°)"),
                 tuple(rows), tuple(vals))


def table3(ik_vs_reference: Mapping[str, DiffStats], columns=None) -> Table:
    """The paper's Table 3: reference - inverse-kinematics angles."""
    return difference_table("Table 3: reference - inverse kinematics", ik_vs_reference, PAPER_TABLE3, columns)


def table4(glove_vs_reference: Mapping[str, DiffStats], calibrated_against: str = "reference",
           columns=None) -> Table:
    """The paper's Table 4: reference - calibrated glove (keys: angle columns), paper per method."""
    paper = PAPER_TABLE4.get(calibrated_against, {})
    return difference_table(f"Table 4: reference - glove (calibrated against {calibrated_against})",
                            glove_vs_reference, paper, columns)


def validators_table(by_validator: Mapping[str, Mapping[str, DiffStats]], used: str) -> Table:
    """The glove against each validator on the same validation takes: per angle (keys: angle columns, the
    sensors' and the DIPs the glove infers), validator - glove mean ± SD and RMS, `used` (the verdict's) first."""
    order = [used] + [m for m in by_validator if m != used]
    cols: list = []
    for m in order:
        cols += [c for c in by_validator[m] if c not in cols]
    rows, vals = [], []
    for c in cols:
        cells, v = (angle_label(c),), ()
        for m in order:
            (pm, rms, n), nums = _stat_cells(by_validator[m].get(c))
            cells, v = cells + (pm, rms), v + nums[:2]
        rows.append(cells + (n,))
        vals.append(v)
    heads = tuple(h for m in order for h in (f"{m}: Δ mean ± SD (°)", f"{m}: RMS (°)"))
    return Table(f"Validation: the glove against the {used} angles (the verdict's) and the "
                 f"{', '.join(m for m in order if m != used)} angles on the validation trials (Δ = validator - glove)",
                 ("angle",) + heads + ("n",), tuple(rows), tuple(vals))


def table2(lengths: Mapping[tuple, Mapping[str, object]]) -> Table:
    """The paper's Table 2: segment lengths (mm) from CoR (I), markers (II), anthropometry (III).

    lengths: (digit, segment) -> {"cor": (mean, sd) | None, "markers": (mean, sd) | None,
    "anthropometry": value | None}; the paper's values for the same segment are put beside ours.
    """
    def ms(v):
        if v is None:
            return ""
        if isinstance(v, (tuple, list)):
            sd = v[1] if len(v) > 1 else None
            return f"{v[0]:.1f} ± {sd_text(sd)}" if sd is not None and np.isfinite(sd) else f"{v[0]:.1f} ({NO_SD})"
        return f"{float(v):.1f}"

    keys = list(lengths) + [k for k in PAPER_TABLE2 if k not in lengths]
    rows, vals = [], []
    for k in keys:
        ours, paper = lengths.get(k, {}), PAPER_TABLE2.get(k, {})
        cells = tuple(ms(ours.get(m)) for m in ("cor", "markers", "anthropometry")) + \
            tuple(ms(paper.get(m)) for m in ("cor", "markers", "anthropometry"))
        rows.append((f"{k[0]} {k[1]}",) + cells)
        vals.append(tuple(ours.get(m) for m in ("cor", "markers", "anthropometry")) +
                    tuple(paper.get(m) for m in ("cor", "markers", "anthropometry")))
    return Table("Table 2: segment lengths (mm)",
                 ("segment", "I CoR", "II markers", "III anthropometry", "paper I", "paper II", "paper III"),
                 tuple(rows), tuple(vals))


def coupling_table(fits: Mapping, validation: Mapping | None = None) -> Table:
    """The DIP-PIP coupling of every finger (handcal.calibration.personalised.coupling_fit.CouplingFit): the model chosen, its
    parameters and jackknife SD, the cross-validated RMS of the held-out DIP, that of every candidate (of the DIP's
    changes where they were fitted on changes, `CouplingFit.fit`), the source, and the glove's DIP
    error on the validation trials (reference - the DIP `apply` infers from the calibrated PIP)."""
    from handcal.calibration.personalised.coupling_fit import MODELS

    rows, vals = [], []
    for f, fit in fits.items():
        p, sd = fit.params_, fit.params_sd_
        if fit.model_ in ("paper", "proportional"):
            par = f"c = {p['c']:.2f}" + (f" ± {sd['c']:.2f}" if "c" in sd else "")
        elif fit.model_ == "affine":
            par = (f"a = {p['a_deg']:+.1f}°" + (f" ± {sd['a_deg']:.1f}" if "a_deg" in sd else "") +
                   f", b = {p['b']:.2f}" + (f" ± {sd['b']:.2f}" if "b" in sd else ""))
        else:
            par = "slopes " + "/".join(f"{v:.2f}" for v in p["slopes"]) + \
                  " at PIP " + "/".join(f"{v:.0f}" for v in p["knots_deg"]) + "°"
        at = fit.dip_sd_deg_
        unc = f"{at['45']:.1f} / {at['90']:.1f}" if at else ""
        cand = ", ".join(f"{k} {fit.candidates_[k]:.2f}" for k in MODELS if k in fit.candidates_
                         and np.isfinite(fit.candidates_[k]))
        v = (validation or {}).get(f"{f}_dip_fe")
        dip_at = fit.predict([45.0, 90.0])
        rows.append((f, fit.model_, par, f"{dip_at[0]:.0f} / {dip_at[1]:.0f}", unc,
                     "" if fit.cv_rms_deg_ is None else f"{fit.cv_rms_deg_:.2f}", cand,
                     "" if v is None else f"{v.rms_deg:.1f}", fit.provenance_))
        vals.append((fit.model_, p, fit.cv_rms_deg_, None if v is None else v.rms_deg))
    return Table("DIP-PIP coupling (DIP inferred from PIP: the IK and the glove)",
                 ("finger", "model", "parameters", "DIP at PIP 45/90° (°)", "± (jackknife, °)", "CV RMS of DIP (°)",
                  "CV RMS of each candidate (°; of DIP's changes where fitted on them)", "glove DIP RMS (°)", "source"), tuple(rows), tuple(vals))


def render_text(table: Table) -> str:
    """Fixed-width text: title, header, rule, rows (first column left-aligned, the rest right)."""
    allrows = [table.columns] + list(table.rows)
    widths = [max(len(str(r[i])) for r in allrows) for i in range(len(table.columns))]

    def line(r):
        return "  ".join(str(c).ljust(widths[0]) if i == 0 else str(c).rjust(widths[i])
                         for i, c in enumerate(r)).rstrip()
    head = line(table.columns)
    return "\n".join([table.title, head, "-" * len(head)] + [line(r) for r in table.rows])
