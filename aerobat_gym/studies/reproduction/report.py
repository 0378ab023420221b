"""Outputs of a reproduction: the paper-vs-ours table and the targets (Markdown), the JSON
summary, the figures, and the output folder that is never overwritten by accident."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from aerobat_gym.params import FDC_NAMES, PitchControlParams
from aerobat_gym.studies import _io

from .costs import (
    EQ9_SCALES,
    FLIP_PITCH,
    FLIP_WEIGHT,
    LIFT_BAND,
    LIFT_WEIGHT,
    ZP_DRIFT_SCALE,
    ZP_MOMENTUM_SCALE,
    ZP_VELOCITY_SCALE,
    eq9_weights,
)
from .flight_metrics import HOLD_TOL, HOLD_WINDOW_S, LIMIT_CYCLE_TOL
from .flights import SAMPLE_DT
from .optimize import gain_bounds
from .paper import (
    PAPER_FDC_NAMES,
    PAPER_FLIGHT_S,
    PAPER_K_C,
    PAPER_L_REF_ZP_MM,
    PAPER_PITCH_REF_DEG,
    PAPER_TRANSIENT_S,
)
from .plots import plot_flight, plot_floquet, plot_limit_cycle, plot_sweep, plot_trim_map
from .run import Reproduction

#: Sample time of the shipped controller, s.
SHIPPED_CONTROL_DT = PitchControlParams().control_dt

#: Exit code of the command line when it refuses to overwrite an earlier reproduction.
EXIT_REFUSED = 2

#: Files one reproduction writes into its output folder.
TABLE_MD = "reproduction.md"
DATA_JSON = "reproduction.json"
OPEN_LOOP_PNG = "open_loop.png"
CLOSED_LOOP_PNG = "closed_loop.png"
LIMIT_CYCLE_PNG = "limit_cycle.png"
TRIM_MAP_PNG = "trim_map.png"
SWEEP_PNG = "reference_sweep.png"
FLOQUET_PNG = "floquet.png"
OUTPUT_FILES = (
    TABLE_MD,
    DATA_JSON,
    OPEN_LOOP_PNG,
    CLOSED_LOOP_PNG,
    LIMIT_CYCLE_PNG,
    TRIM_MAP_PNG,
    SWEEP_PNG,
    FLOQUET_PNG,
)


def _fmt(v: float | None, spec: str = ".2f", unit: str = "") -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:{spec}}{unit}"


def _bounds(rep: Reproduction) -> str:
    """The gain search's bounds, one number when all four agree."""
    hi = gain_bounds(rep.budget, rep.params)[1]
    return f"{hi[0]:g}" if len(set(hi)) == 1 else "[" + ", ".join(f"{v:.3g}" for v in hi) + "]"


def side_by_side(rep: Reproduction) -> list[dict[str, str]]:
    """Rows of the paper-vs-ours table (quantity, paper, ours)."""
    cm, om = rep.closed_metrics, rep.open_metrics
    mapping = ", ".join(f"{a}→{b}" for a, b in zip(PAPER_FDC_NAMES, FDC_NAMES, strict=True))
    zp = ", ".join(f"{n} {v * 1e3:.2f}" for n, v in zip(FDC_NAMES, rep.l_ref_zp, strict=True))
    pzp = ", ".join(f"{n} {v}" for n, v in zip(PAPER_FDC_NAMES, PAPER_L_REF_ZP_MM, strict=True))
    kc = ", ".join(f"{v:+.4f}" for v in rep.K_c)
    lo, hi = cm.hold_window_range_deg
    fq = rep.floquet
    rows = [
        {
            "quantity": "FDC mapping",
            "paper": "l3b, l3c, l8b, l10b (12-link KS)",
            "ours": f"{mapping} (7-link KS; numbers do not transfer)",
        },
        {"quantity": "l_ref,zp (mm)", "paper": pzp, "ours": zp},
        {
            "quantity": "K_c",
            "paper": "[0.42, -0.26, -0.38, -0.097] (units not stated)",
            "ours": f"[{kc}] m/rad (bounds ±{_bounds(rep)})",
        },
        {"quantity": "target pitch", "paper": "33°", "ours": f"{math.degrees(rep.pitch_ref):g}°"},
        {
            "quantity": f"wingbeat-mean pitch over the last {HOLD_WINDOW_S:g} s",
            "paper": "near 33°",
            "ours": f"{lo:.1f}° – {hi:.1f}°",
        },
        {
            "quantity": f"transient (within ±{math.degrees(HOLD_TOL):g}° from then on)",
            "paper": "≈ 2 s",
            "ours": _fmt(cm.transient_s, ".2f", " s"),
        },
        {
            "quantity": f"limit cycle (wingbeat-to-wingbeat change < {LIMIT_CYCLE_TOL:.0%})",
            "paper": "after ≈ 2 s",
            "ours": _fmt(cm.limit_cycle_s, ".1f", " s")
            + f" (final change {100 * cm.final_change:.2g} %)",
        },
        {
            "quantity": "pitch swing within one wingbeat",
            "paper": "not reported",
            "ours": _fmt(cm.swing_deg, ".1f", "°"),
        },
        {
            "quantity": "sink rate, forward speed (world x; the nose started along +x)",
            "paper": "not reported",
            "ours": f"{cm.sink_rate:.2f} m/s, {cm.forward_speed:+.2f} m/s",
        },
        {
            "quantity": "largest Floquet multiplier, longitudinal (lateral)",
            "paper": "not reported (stability shown by simulation)",
            "ours": "not computed"
            if fq is None
            else f"|μ| = {abs(fq.longitudinal[0]):.3f} ({abs(fq.lateral[0]):.3f})",
        },
        {
            "quantity": "open loop at l_ref,zp: largest absolute pitch in the first 2 s",
            "paper": "pitch steadily increases",
            "ours": f"{om.max_abs_pitch_early_deg:.0f}°",
        },
        {
            "quantity": "hover lift at l_ref,zp (body held) / weight",
            "paper": "not reported",
            "ours": f"{rep.lift_to_weight:.3f}",
        },
        {
            "quantity": "flight length, flapping",
            "paper": f"{PAPER_FLIGHT_S:g} s, 10 Hz",
            "ours": f"{rep.closed_loop.t[-1]:g} s, 10 Hz, controller at "
            f"{1 / SHIPPED_CONTROL_DT:g} Hz",
        },
    ]
    return rows


def targets_markdown(rep: Reproduction) -> str:
    """The targets as a Markdown table (requirement, value, met)."""
    lines = ["| target | requirement | ours | met |", "| --- | --- | --- | --- |"]
    for t in rep.targets:
        v = "—" if not math.isfinite(t.value) else f"{t.value:.3g} {t.unit}"
        lines.append(f"| {t.name} | {t.requirement} | {v} | {'yes' if t.met else '**no**'} |")
    return "\n".join(lines)


def table_markdown(rows: list[dict[str, str]]) -> str:
    lines = ["| quantity | paper | ours |", "| --- | --- | --- |"]
    lines += [f"| {r['quantity']} | {r['paper']} | {r['ours']} |" for r in rows]
    return "\n".join(lines)


def existing_outputs(out_dir: str | Path) -> list[str]:
    """Names of the output files already present in ``out_dir``."""
    return _io.existing_outputs(out_dir, OUTPUT_FILES)


def default_out_dir() -> Path:
    """``results/reproduce-YYYYmmdd-HHMMSS`` (relative to the working directory)."""
    return _io.default_out_dir("reproduce")


def to_dict(rep: Reproduction) -> dict[str, Any]:
    """JSON-friendly summary of a reproduction."""
    cm = rep.closed_metrics
    w1, w2, w3 = eq9_weights()
    return {
        "budget": rep.budget.name,
        "seed": rep.seed,
        "params": rep.params.to_dict(),
        "fdc_names": list(FDC_NAMES),
        "paper": {
            "fdc_names": list(PAPER_FDC_NAMES),
            "l_ref_zp_mm": list(PAPER_L_REF_ZP_MM),
            "K_c": list(PAPER_K_C),
            "K_c_units": "not stated",
            "pitch_ref_deg": PAPER_PITCH_REF_DEG,
            "transient_s": PAPER_TRANSIENT_S,
            "flight_s": PAPER_FLIGHT_S,
        },
        "ours": {
            "l_ref_zp_mm": (rep.l_ref_zp * 1e3).tolist(),
            "K_c_m_per_rad": rep.K_c.tolist(),
            "K_c_bounds_m_per_rad": [list(b) for b in gain_bounds(rep.budget, rep.params)],
            "pitch_ref_deg": math.degrees(rep.pitch_ref),
            "control_dt_s": SHIPPED_CONTROL_DT,
            "transient_s": cm.transient_s,
            "limit_cycle_s": cm.limit_cycle_s,
            "hover_lift_to_weight": rep.lift_to_weight,
            "targets_met": rep.targets_met,
        },
        "targets": [t.to_dict() for t in rep.targets],
        "side_by_side": side_by_side(rep),
        "eq9": {
            "scales": list(EQ9_SCALES),
            "weights": [w1, w2, w3],
            "terms_closed_loop": rep.eq9_terms.tolist(),
            "J_closed_loop": float(rep.eq9_terms.sum()),
        },
        "closed_loop": cm.to_dict(),
        "open_loop": rep.open_metrics.to_dict(),
        "floquet": None if rep.floquet is None else rep.floquet.to_dict(),
        "sweep": rep.sweep.to_dict(),
        "trim_map": rep.trim.to_dict(),
        "optimizations": {k: v.to_dict() for k, v in rep.optimizations.items()},
        "smoke_optimizations": rep.smoke,
        "timings_s": rep.timings_s,
        "constants": {
            "hold_tolerance_deg": math.degrees(HOLD_TOL),
            "hold_window_s": HOLD_WINDOW_S,
            "limit_cycle_tolerance": LIMIT_CYCLE_TOL,
            "zero_path": {
                "flip_pitch_deg": math.degrees(FLIP_PITCH),
                "flip_weight": FLIP_WEIGHT,
                "drift_scale_deg_per_wingbeat": math.degrees(ZP_DRIFT_SCALE),
                "velocity_scale_m_s": ZP_VELOCITY_SCALE,
                "momentum_scale_kg_m2_s": ZP_MOMENTUM_SCALE,
                "lift_band": LIFT_BAND,
                "lift_weight": LIFT_WEIGHT,
            },
            "sample_dt_s": SAMPLE_DT,
        },
    }


def write_outputs(
    rep: Reproduction, out_dir: str | Path, *, command: str = "", wall_time_s: float = 0.0
) -> dict[str, Path]:
    """Write the figures, the Markdown tables and the JSON summary; return their paths."""
    p = rep.params
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    ref_deg = math.degrees(rep.pitch_ref)
    paths = {
        "open_loop_png": plot_flight(
            rep.open_loop,
            "Open loop at l_ref,zp = " + " / ".join(f"{v * 1e3:.2f}" for v in rep.l_ref_zp) + " mm",
            d / OPEN_LOOP_PNG,
            p,
        ),
        "closed_loop_png": plot_flight(
            rep.closed_loop,
            f"Closed loop, eq. (8) at {1 / SHIPPED_CONTROL_DT:g} Hz, θ_ref = {ref_deg:.1f}°, "
            f"K_c = {np.array2string(rep.K_c, precision=4)} m/rad",
            d / CLOSED_LOOP_PNG,
            p,
        ),
        "limit_cycle_png": plot_limit_cycle(rep, d / LIMIT_CYCLE_PNG),
        "trim_map_png": plot_trim_map(rep, d / TRIM_MAP_PNG),
        "sweep_png": plot_sweep(rep, d / SWEEP_PNG),
    }
    if rep.floquet is not None:
        paths["floquet_png"] = plot_floquet(rep, d / FLOQUET_PNG)
    md = [
        f"# Reproduction of the paper's pitch stabilization ({rep.budget.name} budget)",
        "",
        table_markdown(side_by_side(rep)),
        "",
        f"## Targets ({rep.targets_met} of {len(rep.targets)} met)",
        "",
        targets_markdown(rep),
        "",
        f"Command: `{command}`; wall time {wall_time_s:.1f} s.",
        "",
    ]
    (d / TABLE_MD).write_text("\n".join(md), encoding="utf-8")
    paths["table_md"] = d / TABLE_MD
    data = to_dict(rep)
    data["meta"] = _io.provenance(command, wall_time_s)
    (d / DATA_JSON).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    paths["data_json"] = d / DATA_JSON
    return paths
