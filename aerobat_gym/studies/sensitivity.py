"""FDC sensitivity study, the paper's Fig. 2D on this project's linkage [docs/model.md §2-3, §7].

Each FDC (L3b, L3c, L5a, L5b; docs/model.md §3 maps them to the paper's l3b, l3c, l8b, l10b)
is moved alone across its verified range (``AerobatParams.fdc_min`` to ``fdc_max``) with the
other three at nominal. At every setting the KS is solved over one crank cycle and we record:

* the elbow and wingtip paths in the KS plane (p1, p2) = (body y, body z) of the left wing;
* the humerus (theta5) and radius (theta6) amplitudes, (max - min) / 2 over the cycle;
* the cycle-mean lift (world z force) and pitch moment at 10 Hz flapping, with the body held
  still and level in still air and the massed wings exactly on the KS (both wings at the KS
  humerus and radius angles and rates), the moment about the instantaneous system CoM with
  gravity included (:func:`aerobat_gym.physics.loads.held_body_loads`, with the model's
  balance, its plates' periodic feathering response and its inflow when the model has them).
  The crank is sampled uniformly, which at constant crank speed is uniform in time, so the
  sample mean is the cycle mean;
* the lift at the hover trim pitch, the pitch at which the nominal setting's cycle-mean force is
  vertical (the feathered plates of the robot as built push mostly along body x, so a level
  body's world-z force is not its hover lift; a still body's body-frame loads do not depend on
  its pitch), and the moment per unit of that lift, the lever arm the FDCs can move.

Sign of the pitch moment: pitch is positive nose up [docs/model.md §1], and a positive body-y moment
turns the nose (body x) towards -z, i.e. nose *down*. The study reports the nose-up pitch
moment, -M_y, as "pitch moment (nose up +)".

The sensitivity d/dl of each quantity is a central difference at nominal with a step of
:data:`SLOPE_STEP` times the nominal length, per millimetre.

Command line::

    python -m aerobat_gym.studies.sensitivity [--model NAME] [--out DIR] [--levels N]
        [--points M] [--load-points K] [--force]

runs on the named model (a key of :data:`aerobat_gym.params.MODELS`, default
:data:`DEFAULT_MODEL`, the default parameters; the output and ``sensitivity.json`` name it),
writes two PNG figures, ``sensitivity.md`` and ``sensitivity.json`` into DIR (default
``results/sensitivity-YYYYmmdd-HHMMSS``) and prints the table. It refuses (exit code 2) to
overwrite an earlier study in DIR unless ``--force`` is given.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aerobat_gym.params import FDC_NAMES, MODELS, AerobatParams, model_name, model_params
from aerobat_gym.physics.linkage import JOINT_NAMES, solve_cycle, solve_linkage
from aerobat_gym.physics.loads import held_body_loads, wing_cycle
from aerobat_gym.studies import _io

#: Files one study writes into its output folder.
PATHS_PNG = "sensitivity_paths.png"
METRICS_PNG = "sensitivity_metrics.png"
TABLE_MD = "sensitivity.md"
DATA_JSON = "sensitivity.json"
OUTPUT_FILES = (PATHS_PNG, METRICS_PNG, TABLE_MD, DATA_JSON)

#: Central-difference step of the d/dl slopes, as a fraction of the nominal length [ours]:
#: small against every range (the narrowest side, L3c below nominal, is 2.5 %) and large
#: against the Newton tolerance.
SLOPE_STEP = 0.01

#: Exit code of the command line when it refuses to overwrite a study.
EXIT_REFUSED = 2

#: The model of the command line without ``--model``: the one :class:`AerobatParams` defaults to.
DEFAULT_MODEL = "as_built"

_I_ELBOW = JOINT_NAMES.index("elbow")
_I_WINGTIP = JOINT_NAMES.index("wingtip")
_I_SHOULDER = JOINT_NAMES.index("shoulder")
_I_CRANK_PIVOT = JOINT_NAMES.index("crank_pivot")

#: Reported quantities: (key, column heading, display unit, factor from the stored SI value).
METRICS: tuple[tuple[str, str, str, float], ...] = (
    ("humerus_amplitude_deg", "humerus amplitude", "deg", 1.0),
    ("radius_amplitude_deg", "radius amplitude", "deg", 1.0),
    ("mean_lift", "mean lift", "mN", 1e3),
    ("mean_pitch_moment_up", "pitch moment (nose up +)", "mN·m", 1e3),
    ("hover_lift", "lift at hover trim pitch", "mN", 1e3),
    ("moment_per_lift", "moment / lift", "mm", 1e3),
)


@dataclass(frozen=True)
class LevelResult:
    """One FDC setting: KS paths over a cycle and the cycle-mean aerodynamic load.

    Attributes:
        fdc: name of the FDC moved away from nominal, or None for the nominal setting.
        position: normalized position of that FDC in its range, 0 at fdc_min, 1 at fdc_max
            (for the nominal setting: NaN).
        fdc_lengths: (4,) L3b, L3c, L5a, L5b, m.
        elbow_ks: (M, 2) elbow path in the KS plane (body y, body z), m.
        wingtip_ks: (M, 2) wingtip path in the KS plane, m.
        humerus_amplitude_deg: (max - min) / 2 of theta5 over the cycle, deg.
        radius_amplitude_deg: (max - min) / 2 of theta6 over the cycle, deg.
        mean_force_world: (3,) cycle-mean aerodynamic force, world coordinates, N.
        mean_moment_body: (3,) cycle-mean moment about the system CoM, body coordinates,
            N m (positive y is nose down).
        hover_trim_pitch: the pitch (nose up, rad) at which the nominal setting's cycle-mean
            force is vertical, the same for every setting of one study (0 for plates whose
            level force is vertical).
    """

    fdc: str | None
    position: float
    fdc_lengths: np.ndarray
    elbow_ks: np.ndarray
    wingtip_ks: np.ndarray
    humerus_amplitude_deg: float
    radius_amplitude_deg: float
    mean_force_world: np.ndarray
    mean_moment_body: np.ndarray
    hover_trim_pitch: float = 0.0

    @property
    def mean_lift(self) -> float:
        """Cycle-mean lift (world z force) of the level body, N."""
        return float(self.mean_force_world[2])

    @property
    def hover_lift(self) -> float:
        """Cycle-mean world-vertical force with the body held at :attr:`hover_trim_pitch`, N:
        the level body's force rotated by that pitch (x forward, z up, nose up positive)."""
        fx, fz = float(self.mean_force_world[0]), float(self.mean_force_world[2])
        th = self.hover_trim_pitch
        return fx * math.sin(th) + fz * math.cos(th)

    @property
    def moment_per_lift(self) -> float:
        """Nose-up pitch moment over :attr:`hover_lift`, m (NaN where that lift is zero)."""
        lift = self.hover_lift
        return self.mean_pitch_moment_up / lift if lift != 0.0 else math.nan

    @property
    def mean_pitch_moment_up(self) -> float:
        """Cycle-mean nose-up pitch moment, -M_y (body), N m."""
        return -float(self.mean_moment_body[1])

    def value(self, key: str) -> float:
        """A reported quantity by its :data:`METRICS` key, in display units."""
        factor = {m[0]: m[3] for m in METRICS}[key]
        return float(getattr(self, key)) * factor


@dataclass(frozen=True)
class SensitivityResult:
    """Outcome of :func:`run_sensitivity`.

    Attributes:
        nominal: the all-nominal setting.
        sweeps: per FDC name, its ``num_levels`` settings from fdc_min to fdc_max.
        slopes: per FDC name and :data:`METRICS` key, d(quantity)/dl at nominal in display
            units per mm (deg/mm, mN/mm, mN·m/mm, mm/mm).
        params: the parameters used.
        num_points: crank samples per cycle of the paths and amplitudes.
        crank_rate: crank speed, rad/s.
        load_points: crank samples per cycle of the loads.
        model: the key of :data:`aerobat_gym.params.MODELS` whose parameters ``params`` are,
            or :data:`~aerobat_gym.params.CUSTOM_MODEL`.
    """

    nominal: LevelResult
    sweeps: dict[str, tuple[LevelResult, ...]]
    slopes: dict[str, dict[str, float]]
    params: AerobatParams
    num_points: int
    crank_rate: float
    load_points: int
    model: str

    def table_markdown(self) -> str:
        """The results table (nominal once, each FDC at min and max) as Markdown."""
        nom = self.nominal
        head = ["FDC", "setting", "length mm"]
        for _, name, unit, _ in METRICS:
            head += [f"{name} {unit}", "Δ"]
        lines = [_md_row(head), _md_row(["---"] * len(head))]
        nom_len = " / ".join(f"{v * 1e3:.2f}" for v in nom.fdc_lengths)
        row = ["all", "nominal", nom_len]
        for key, *_ in METRICS:
            row += [f"{nom.value(key):.3f}", ""]
        lines.append(_md_row(row))
        for i, fdc in enumerate(FDC_NAMES):
            for setting, level in (("min", self.sweeps[fdc][0]), ("max", self.sweeps[fdc][-1])):
                row = [fdc, setting, f"{level.fdc_lengths[i] * 1e3:.2f}"]
                for key, *_ in METRICS:
                    v = level.value(key)
                    row += [f"{v:.3f}", f"{v - nom.value(key):+.3f}"]
                lines.append(_md_row(row))
        return "\n".join(lines)

    def slopes_markdown(self) -> str:
        """The d/dl sensitivity table (central slope at nominal, per mm) as Markdown."""
        head = ["FDC", "nominal mm", "range mm"]
        head += [f"d({name})/dl {unit}/mm" for _, name, unit, _ in METRICS]
        lines = [_md_row(head), _md_row(["---"] * len(head))]
        p = self.params
        for i, fdc in enumerate(FDC_NAMES):
            row = [
                fdc,
                f"{p.linkage.fdc_nominal[i] * 1e3:.2f}",
                f"{p.fdc_min[i] * 1e3:.2f} – {p.fdc_max[i] * 1e3:.2f}",
            ]
            row += [f"{self.slopes[fdc][key]:+.3f}" for key, *_ in METRICS]
            lines.append(_md_row(row))
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (no paths): settings, quantities and slopes."""

        def level_dict(lv: LevelResult) -> dict[str, Any]:
            return {
                "fdc": lv.fdc,
                "position": None if math.isnan(lv.position) else lv.position,
                "fdc_lengths_mm": [v * 1e3 for v in lv.fdc_lengths],
                "humerus_amplitude_deg": lv.humerus_amplitude_deg,
                "radius_amplitude_deg": lv.radius_amplitude_deg,
                "mean_lift_mN": lv.mean_lift * 1e3,
                "mean_pitch_moment_nose_up_mNm": lv.mean_pitch_moment_up * 1e3,
                "hover_lift_mN": lv.hover_lift * 1e3,
                "moment_per_lift_mm": lv.moment_per_lift * 1e3,
                "mean_force_world_mN": [v * 1e3 for v in lv.mean_force_world],
                "mean_moment_body_mNm": [v * 1e3 for v in lv.mean_moment_body],
            }

        p = self.params
        return {
            "model": self.model,
            "mass_balance_mm": p.balance * 1e3,
            "feathering": p.feathering.enabled,
            "inflow": p.inflow.enabled,
            "hover_trim_pitch_deg": math.degrees(self.nominal.hover_trim_pitch),
            "fdc_names": list(FDC_NAMES),
            "fdc_nominal_mm": [v * 1e3 for v in p.linkage.fdc_nominal],
            "fdc_min_mm": [v * 1e3 for v in p.fdc_min],
            "fdc_max_mm": [v * 1e3 for v in p.fdc_max],
            "flap_frequency_hz": self.crank_rate / (2.0 * math.pi),
            "num_points": self.num_points,
            "load_points": self.load_points,
            "num_levels": len(self.sweeps[FDC_NAMES[0]]),
            "slope_step_fraction": SLOPE_STEP,
            "sign_convention": "pitch moment (nose up +) = -M_y (body); positive M_y is nose down",
            "nominal": level_dict(self.nominal),
            "sweeps": {f: [level_dict(lv) for lv in self.sweeps[f]] for f in FDC_NAMES},
            "slopes_per_mm": self.slopes,
        }


def _md_row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def evaluate_setting(
    fdc_lengths,
    params: AerobatParams | None = None,
    num_points: int = 360,
    *,
    fdc: str | None = None,
    position: float = math.nan,
    load_points: int | None = None,
    hover_trim_pitch: float = 0.0,
) -> LevelResult:
    """Solve one FDC setting over a crank cycle and average the aerodynamic load.

    Args:
        fdc_lengths: (4,) L3b, L3c, L5a, L5b, m.
        params: model parameters (default :class:`AerobatParams`); the crank speed is
            ``params.crank.omega_ref`` (10 Hz by default).
        num_points: crank samples per cycle of the paths and amplitudes.
        fdc, position: labels stored in the result (see :class:`LevelResult`).
        load_points: crank samples per cycle of the loads (default ``num_points``).
        hover_trim_pitch: stored in the result (see :class:`LevelResult`), rad.

    Raises:
        LinkageError: the linkage does not close somewhere on the cycle.
        InflowConvergenceError: the held body's inflow finds no fixed point at this setting.
    """
    p = params or AerobatParams()
    lens = np.asarray(fdc_lengths, dtype=float)
    cycle = solve_cycle(lens, p, num_points)
    n_loads = num_points if load_points is None else load_points
    loads = held_body_loads(wing_cycle(lens, p, n_loads), params=p)
    return LevelResult(
        fdc=fdc,
        position=float(position),
        fdc_lengths=lens.copy(),
        elbow_ks=cycle.joints_ks[:, _I_ELBOW].copy(),
        wingtip_ks=cycle.joints_ks[:, _I_WINGTIP].copy(),
        humerus_amplitude_deg=math.degrees(0.5 * float(np.ptp(cycle.humerus))),
        radius_amplitude_deg=math.degrees(0.5 * float(np.ptp(cycle.radius))),
        mean_force_world=loads.mean_force_world,
        mean_moment_body=loads.mean_moment_com_body,
        hover_trim_pitch=float(hover_trim_pitch),
    )


def run_sensitivity(
    params: AerobatParams | None = None,
    num_levels: int = 5,
    num_points: int = 360,
    *,
    load_points: int | None = None,
    progress: bool = False,
) -> SensitivityResult:
    """Move each FDC alone across its verified range and record paths, amplitudes and loads.

    Args:
        params: model parameters (default :class:`AerobatParams`, the robot as built); the
            loads use its balance, feathering and inflow.
        num_levels: settings per FDC, evenly spaced from fdc_min to fdc_max (>= 2).
        num_points: crank samples per cycle of the paths and amplitudes (>= 4).
        load_points: crank samples per cycle of the loads (>= 4; default ``num_points``).
        progress: show a tqdm progress bar over the settings (on stderr).

    Returns:
        The nominal setting, the sweeps and the d/dl slopes at nominal.
    """
    p = params or AerobatParams()
    if not (isinstance(num_levels, int) and num_levels >= 2):
        raise ValueError(f"num_levels must be an integer >= 2 (min and max), got {num_levels!r}")
    if not (isinstance(num_points, int) and num_points >= 4):
        raise ValueError(f"num_points must be an integer >= 4, got {num_points!r}")
    n_loads = num_points if load_points is None else load_points
    if not (isinstance(n_loads, int) and n_loads >= 4):
        raise ValueError(f"load_points must be an integer >= 4, got {load_points!r}")
    nominal_lengths = np.array(p.linkage.fdc_nominal)
    lo, hi = np.array(p.fdc_min), np.array(p.fdc_max)
    positions = np.linspace(0.0, 1.0, num_levels)

    # every setting to solve: (fdc index or None, normalized position or NaN, lengths)
    jobs: list[tuple[int | None, float, np.ndarray]] = [(None, math.nan, nominal_lengths)]
    for i in range(len(FDC_NAMES)):
        for s in positions:
            lens = nominal_lengths.copy()
            lens[i] = lo[i] + s * (hi[i] - lo[i])
            jobs.append((i, float(s), lens))
    for i in range(len(FDC_NAMES)):
        for sign in (-1.0, 1.0):
            lens = nominal_lengths.copy()
            lens[i] *= 1.0 + sign * SLOPE_STEP
            jobs.append((i, math.nan, lens))

    iterator: Any = jobs
    if progress:
        from tqdm import tqdm

        iterator = tqdm(jobs, desc="FDC settings", unit="setting")
    results: list[LevelResult] = []
    trim = 0.0
    for i, s, lens in iterator:
        fdc = None if i is None else FDC_NAMES[i]
        lv = evaluate_setting(lens, p, num_points, fdc=fdc, position=s, load_points=n_loads,
                              hover_trim_pitch=trim)  # fmt: skip
        if not results:  # the nominal setting comes first and fixes the hover trim pitch
            trim = math.atan2(float(lv.mean_force_world[0]), float(lv.mean_force_world[2]))
            lv = dataclasses.replace(lv, hover_trim_pitch=trim)
        results.append(lv)

    nominal = results[0]
    n4 = len(FDC_NAMES)
    sweeps = {
        f: tuple(results[1 + i * num_levels : 1 + (i + 1) * num_levels])
        for i, f in enumerate(FDC_NAMES)
    }
    slope_runs = results[1 + n4 * num_levels :]
    slopes: dict[str, dict[str, float]] = {}
    for i, f in enumerate(FDC_NAMES):
        down, up = slope_runs[2 * i], slope_runs[2 * i + 1]
        dl_mm = (up.fdc_lengths[i] - down.fdc_lengths[i]) * 1e3
        slopes[f] = {key: (up.value(key) - down.value(key)) / dl_mm for key, *_ in METRICS}
    return SensitivityResult(
        nominal=nominal,
        sweeps=sweeps,
        slopes=slopes,
        params=p,
        num_points=num_points,
        crank_rate=p.crank.omega_ref,
        load_points=n_loads,
        model=model_name(p),
    )


# figures
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _closed(path_ks: np.ndarray) -> np.ndarray:
    """(M + 1, 2) path in mm with the first point repeated, so the loop is drawn closed."""
    return np.vstack([path_ks, path_ks[:1]]) * 1e3


def plot_paths(result: SensitivityResult, path: str | Path) -> Path:
    """2x2 figure of elbow and wingtip paths in the KS plane, one panel per FDC (PNG)."""
    plt = _pyplot()
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    p = result.params
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(2, 2, figsize=(12, 10.5), constrained_layout=True)
    nom = result.nominal
    # the fixed pivots are the same at every setting; take them from a one-pose solve
    joints = solve_linkage(-0.5 * math.pi, None, p).joints_ks * 1e3
    shoulder, crank_pivot = joints[_I_SHOULDER], joints[_I_CRANK_PIVOT]
    elbow_nom, tip_nom = joints[_I_ELBOW], joints[_I_WINGTIP]
    for i, (ax, fdc) in enumerate(zip(axes.flat, FDC_NAMES, strict=True)):
        lo_mm, hi_mm = p.fdc_min[i] * 1e3, p.fdc_max[i] * 1e3
        norm = Normalize(lo_mm, hi_mm)
        # elbow arcs of one FDC share a circle about the shoulder: draw the longest first so
        # that each shorter one stays visible on top of it
        for lv in sorted(result.sweeps[fdc], key=lambda lv: -lv.humerus_amplitude_deg):
            colour = cmap(norm(lv.fdc_lengths[i] * 1e3))
            for pts in (lv.elbow_ks, lv.wingtip_ks):
                c = _closed(pts)
                ax.plot(c[:, 0], c[:, 1], color=colour, lw=2.2)
        for pts in (nom.elbow_ks, nom.wingtip_ks):
            c = _closed(pts)
            ax.plot(c[:, 0], c[:, 1], color="k", lw=1.3, ls=(0, (4, 3)))
        # the nominal arm at theta1 = -90 deg, for orientation
        arm = np.array([shoulder, elbow_nom, tip_nom])
        ax.plot(arm[:, 0], arm[:, 1], color="0.6", lw=1.0, zorder=0)
        ax.plot(*shoulder, "o", ms=8, mfc="w", mec="k", mew=1.5, zorder=5)
        ax.plot(*crank_pivot, "s", ms=7, mfc="tab:red", mec="k", zorder=5)
        ax.annotate("shoulder", shoulder, xytext=(6, -14), textcoords="offset points", fontsize=9)
        ax.annotate("crank pivot", crank_pivot, xytext=(0, -16), textcoords="offset points",
                    fontsize=9, ha="center")  # fmt: skip
        elbow_top = nom.elbow_ks[np.argmax(nom.elbow_ks[:, 1])] * 1e3
        ax.annotate("elbow", elbow_top, xytext=(-6, -4), textcoords="offset points", fontsize=9,
                    ha="right")  # fmt: skip
        # label the wingtip loop from the empty lower right, pointing at its lower edge
        tip_mm = nom.wingtip_ks * 1e3
        target = tip_mm[np.argmin(np.hypot(tip_mm[:, 0] - 110.0, tip_mm[:, 1] + 95.0))]
        ax.annotate("wingtip", target, xytext=(35, -30), textcoords="offset points", fontsize=9,
                    arrowprops={"arrowstyle": "-", "color": "0.3", "lw": 0.8})  # fmt: skip
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_title(
            f"{fdc}: {lo_mm:.2f} – {hi_mm:.2f} mm (nominal {p.linkage.fdc_nominal[i] * 1e3:.2f})"
        )
        ax.set_xlabel("p1 = body y (mm)")
        ax.set_ylabel("p2 = body z (mm)")
        cb = fig.colorbar(ScalarMappable(norm, cmap), ax=ax, shrink=0.85, pad=0.01)
        cb.set_label(f"{fdc} (mm)")
    fig.suptitle(
        "Elbow and wingtip paths of the left wing, one FDC moved at a time "
        "(black dashed: nominal; grey: nominal arm at crank −90°)",
        fontsize=12,
    )
    out = Path(path)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def plot_metrics(result: SensitivityResult, path: str | Path) -> Path:
    """2x2 line charts of amplitudes and cycle-mean loads against normalized FDC position."""
    plt = _pyplot()
    p = result.params
    fig, axes = plt.subplots(3, 2, figsize=(11, 11.5), constrained_layout=True, sharex=True)
    colours = plt.get_cmap("tab10")
    nom = result.nominal
    nominal_pos = [
        (p.linkage.fdc_nominal[i] - p.fdc_min[i]) / (p.fdc_max[i] - p.fdc_min[i])
        for i in range(len(FDC_NAMES))
    ]
    for ax, (key, name, unit, _) in zip(axes.flat, METRICS, strict=True):
        ax.axhline(nom.value(key), color="k", lw=0.8, ls=":", label="nominal")
        if key in ("mean_lift", "hover_lift"):
            weight = p.mass.total_mass * p.world.gravity * 1e3
            ax.axhline(weight, color="tab:red", lw=1.0, ls="--", label=f"weight {weight:.0f} mN")
        if key == "mean_pitch_moment_up":
            ax.axhline(0.0, color="0.5", lw=0.8)
        for i, fdc in enumerate(FDC_NAMES):
            # the nominal setting is a point of every sweep, between two of its levels
            pts = sorted(
                [(lv.position, lv.value(key)) for lv in result.sweeps[fdc]]
                + [(nominal_pos[i], nom.value(key))]
            )
            x, y = zip(*pts, strict=True)
            ax.plot(x, y, "o-", color=colours(i), lw=1.6, ms=4, label=fdc)
            ax.plot(nominal_pos[i], nom.value(key), "*", color=colours(i), ms=11, mec="k",
                    mew=0.5)  # fmt: skip
        ax.set_title(f"{name} ({unit})")
        ax.set_ylabel(unit)
        ax.grid(True, lw=0.4, alpha=0.5)
    for ax in axes[-1]:
        ax.set_xlabel("normalized FDC position (0 = min, 1 = max)")
    axes[0, 0].legend(fontsize=9, loc="best")
    axes[1, 0].legend(fontsize=9, loc="best")
    fig.suptitle(
        f"{result.model}: one FDC moved at a time, {result.crank_rate / (2 * math.pi):.0f} Hz "
        "flapping, body held still (stars: nominal length)",
        fontsize=12,
    )
    out = Path(path)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


# output folder and command line
def existing_outputs(out_dir: str | Path) -> list[str]:
    """Names of the output files already present in ``out_dir``."""
    return _io.existing_outputs(out_dir, OUTPUT_FILES)


def default_out_dir() -> Path:
    """``results/sensitivity-YYYYmmdd-HHMMSS`` (relative to the working directory)."""
    return _io.default_out_dir("sensitivity")


def write_outputs(
    result: SensitivityResult, out_dir: str | Path, *, command: str = "", wall_time_s: float = 0.0
) -> dict[str, Path]:
    """Write the figures, the Markdown table and the JSON summary; return their paths."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = {
        "paths_png": plot_paths(result, d / PATHS_PNG),
        "metrics_png": plot_metrics(result, d / METRICS_PNG),
    }
    md = [
        "# FDC sensitivity study",
        "",
        f"Model {result.model} ({_io.model_summary(result.params)}). "
        f"{result.crank_rate / (2 * math.pi):.0f} Hz flapping, body held still in still air, "
        f"{result.num_points} crank samples per cycle ({result.load_points} for the loads), "
        f"{len(result.sweeps[FDC_NAMES[0]])} settings per FDC. "
        "Pitch moment (nose up +) = -M_y (body); hover trim pitch "
        f"{math.degrees(result.nominal.hover_trim_pitch):.1f}° (the nominal setting's force "
        "vertical); Δ = change from nominal.",
        "",
        result.table_markdown(),
        "",
        f"Sensitivity at nominal (central difference, step {SLOPE_STEP:.0%} of nominal):",
        "",
        result.slopes_markdown(),
        "",
    ]
    (d / TABLE_MD).write_text("\n".join(md), encoding="utf-8")
    paths["table_md"] = d / TABLE_MD
    data = result.to_dict()
    data["meta"] = _io.provenance(command, wall_time_s)
    (d / DATA_JSON).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    paths["data_json"] = d / DATA_JSON
    return paths


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog or "python -m aerobat_gym.studies.sensitivity",
        description="FDC sensitivity study (the paper's Fig. 2D): KS paths, amplitudes and "
        "cycle-mean lift and pitch moment with each FDC moved across its range.",
    )
    parser.add_argument(
        "--model", choices=tuple(MODELS), default=DEFAULT_MODEL,
        help=f"the robot (default {DEFAULT_MODEL}, the default parameters; paper_2021 is the "
        "v1 tasks' robot)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=None,
        help="output folder (default results/sensitivity-YYYYmmdd-HHMMSS)",
    )  # fmt: skip
    parser.add_argument("--levels", type=int, default=5, help="settings per FDC (default 5)")
    parser.add_argument(
        "--points", type=int, default=360, help="crank samples per cycle (default 360)"
    )
    parser.add_argument(
        "--load-points", type=int, default=None,
        help="crank samples per cycle of the loads (default: --points)",
    )  # fmt: skip
    parser.add_argument(
        "--force", action="store_true", help="overwrite an earlier study in the output folder"
    )
    return parser


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """Command line: run the study, write its outputs, print the table and the paths."""
    args = build_parser(prog).parse_args(argv)
    out_dir = args.out if args.out is not None else default_out_dir()
    clash = existing_outputs(out_dir)
    if clash and not args.force:
        print(
            f"error: output folder {out_dir} already holds a sensitivity study "
            f"({', '.join(clash)}); pass a new --out, or --force to overwrite it",
            file=sys.stderr,
        )
        return EXIT_REFUSED
    if args.levels < 2:
        print(f"error: --levels must be >= 2, got {args.levels}", file=sys.stderr)
        return EXIT_REFUSED
    if args.points < 4:
        print(f"error: --points must be >= 4, got {args.points}", file=sys.stderr)
        return EXIT_REFUSED
    if args.load_points is not None and args.load_points < 4:
        print(f"error: --load-points must be >= 4, got {args.load_points}", file=sys.stderr)
        return EXIT_REFUSED
    params = model_params(args.model)
    print(f"model {args.model} ({_io.model_summary(params)})")
    t0 = time.perf_counter()
    result = run_sensitivity(
        params, args.levels, args.points, load_points=args.load_points, progress=True
    )
    wall = time.perf_counter() - t0
    command = " ".join([Path(sys.argv[0]).name, *(sys.argv[1:] if argv is None else argv)])
    paths = write_outputs(result, out_dir, command=command, wall_time_s=wall)
    print(result.table_markdown())
    print()
    print("d/dl at nominal (per mm):")
    print(result.slopes_markdown())
    print()
    print(f"study took {wall:.1f} s; wrote:")
    for path in paths.values():
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
