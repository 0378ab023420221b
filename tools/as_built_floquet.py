"""Floquet multipliers of the as-built closed loop at one calibration point, with its whole state
(docs/as_built_flight.md, "Stability").

    python tools/as_built_floquet.py '{"mass.balance": 0.0, "feathering.stiffness_radius": 0.09,
        "feathering.stiffness_humerus": 0.0045}' --zp-mm 8.52,7.25,10.90,10.58
        --kc 0.0129,0.0022,-0.0075,-0.0033 [--dt 0.00125] [--settle 5] [--ref-deg 33]

The overrides are a JSON object of ``AerobatParams.as_built()`` overrides (dotted keys, as
tools/as_built_point.py prints them), ``--zp-mm`` the zero path (mm) and ``--kc`` the gains
(m/rad) of eq. (8). A zero path printed to 0.01 mm may fall just outside the FDC box: a value
within 0.005 mm of it is put on the box's end (and said so), one further out is an error.

The period map is linearized by :func:`~aerobat_gym.studies.reproduction.floquet_multipliers`
over its reduced state with the feathering and the inflow (34 components). Prints both blocks'
multipliers (modulus, real and imaginary parts), the largest one's eigenvector by its dominant
components, how far the base state is from the mirror plane, and for the lateral block the
cycle-mean lateral derivatives with the body held at the cycle's mean pitch, velocity and FDC
lengths (``held_body_loads``, the inflow frozen at its cycle value since it lags the
wingbeat), and the body drag's share: side force Y, roll moment L and yaw moment N (body
axes, x forward, y left, z up; about the system CoM) against the roll rate p, the yaw rate r
and the sideslip velocity v. Signs that damp: L_p < 0, N_r < 0; that restore (flying forward):
L_v > 0 (dihedral: slipping left raises the left wing), N_v > 0 (weathercock).
Ends with one JSON line of the figures. Under a minute of compute on the development VM at
2.5 ms once the kernels are compiled.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from aerobat_gym.control import pitch_law
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics.dynamics import body_drag, pack_mass_properties
from aerobat_gym.physics.loads import held_body_loads, wing_cycle
from aerobat_gym.physics.so3 import rotation_from_euler
from aerobat_gym.studies.reproduction import floquet as fq
from aerobat_gym.studies.reproduction.flights import wingbeat_period

#: How far a zero path given to 0.01 mm may lie outside the box, m (half the last digit).
ZP_ROUNDING = 0.005e-3
#: Steps of the held-body derivatives: roll and yaw rate (rad/s), sideslip velocity (m/s).
#: Small against the cycle's rates and speeds, large against the feathering's periodic
#: solution's error.
RATE_STEP = 0.05
SLIP_STEP = 0.05


def _unit(name: str) -> str:
    if name.startswith("inflow_force"):
        return "N"
    if name.startswith("inflow_sum"):
        return "N s"
    if name.startswith(("v_", "inflow_v")) or (name.startswith("L") and name.endswith("_rate")):
        return "m/s"
    if name.startswith("L"):
        return "m"
    if name.startswith("omega") or name.endswith("_rate"):
        return "rad/s"
    return "rad"


def _vector(values, n: int, name: str, scale: float, unit: str) -> np.ndarray:
    try:
        a = np.array([float(v) for v in values.split(",")]) * scale
    except ValueError:
        raise SystemExit(f"{name} {values!r}: want {n} comma-separated numbers ({unit})") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise SystemExit(f"{name} {values!r}: want {n} finite comma-separated numbers ({unit})")
    return a


def _zero_path(zp: np.ndarray, p: AerobatParams) -> np.ndarray:
    lo, hi = np.array(p.fdc_min), np.array(p.fdc_max)
    for i, name in enumerate(("L3b", "L3c", "L5a", "L5b")):
        if not lo[i] - ZP_ROUNDING <= zp[i] <= hi[i] + ZP_ROUNDING:
            raise SystemExit(
                f"--zp-mm: {name} = {zp[i] * 1e3:.4f} mm is outside the FDC box "
                f"[{lo[i] * 1e3:.4f}, {hi[i] * 1e3:.4f}] mm"
            )
        if not lo[i] <= zp[i] <= hi[i]:
            print(f"note: {name} = {zp[i] * 1e3:.4f} mm put on the box's end "
                  f"({min(max(zp[i], lo[i]), hi[i]) * 1e3:.4f} mm)", file=sys.stderr)  # fmt: skip
    return np.clip(zp, lo, hi)


def _dominant(vec: np.ndarray, idx, layout: fq.ReducedState, top: int = 5) -> list[dict]:
    """The eigenvector's largest components, measured in finite-difference steps (so that
    m, rad and N compare), the phase turned so the largest is real and positive."""
    v = vec / layout.eps[list(idx)]
    k = int(np.argmax(np.abs(v)))
    v = v * (abs(v[k]) / v[k])
    v = v / abs(v[k])
    order = np.argsort(-np.abs(v))[:top]
    out = []
    for m in order:
        name = layout.names[idx[m]]
        raw = v[m] * layout.eps[idx[m]]
        out.append({"name": name, "rel": [float(v[m].real), float(v[m].imag)],
                    "per_eps": float(abs(v[m])), "unit": _unit(name),
                    "raw": [float(raw.real), float(raw.imag)]})  # fmt: skip
    return out


def cycle_means(p: AerobatParams, state, zp, kc, ref: float, control_dt: float) -> dict:
    """Means over one wingbeat of the cycle from the packed ``state``: pitch (rad), world and
    body velocity (m/s), FDC lengths (m), sampled every physics step."""
    sim = Simulator(p)
    sim.set_state(np.asarray(state)[None])
    per_tick = round(control_dt / p.dt)
    ticks = round(wingbeat_period(p) / control_dt)
    pitch, vw, vb, fdc = [], [], [], []
    for _ in range(ticks):
        refs = np.clip(pitch_law(sim.pitch(), ref, zp, kc, -np.inf, np.inf), sim.fdc_min,
                       sim.fdc_max)  # fmt: skip
        for _ in range(per_tick):
            sim.step(refs, p.dt)
            R = sim.rotation()[0]
            pitch.append(sim.pitch()[0])
            vw.append(sim.body_velocity()[0])
            vb.append(R.T @ sim.body_velocity()[0])
            fdc.append(sim.fdc_lengths()[0, :4])
    return {
        "pitch": float(np.mean(pitch)),
        "v_world": np.mean(vw, axis=0),
        "v_body": np.mean(vb, axis=0),
        "fdc": np.clip(np.mean(fdc, axis=0), sim.fdc_min, sim.fdc_max),
        "inflow_body": np.array(sim.named.state.inflow_velocity[0]),
    }


def lateral_derivatives(p: AerobatParams, means: dict) -> dict:
    """Cycle-mean Y, L, N derivatives against p, r, v with the body held (see the module
    docstring): the wings' (``held_body_loads``, inflow frozen) and the body drag's."""
    frozen = p.replace({"inflow.enabled": False})
    cyc = wing_cycle(means["fdc"], frozen, 72)
    pitch = means["pitch"]
    R = rotation_from_euler(0.0, pitch, 0.0)  # the held body's attitude
    # the wings see the cycle's induced velocity on top of the (zero) wind; the body does not
    wind = R @ means["inflow_body"]
    v0 = np.asarray(means["v_world"], dtype=float)
    mp = pack_mass_properties(p)

    def loads(omega=(0.0, 0.0, 0.0), dv=0.0):
        v = v0 + dv * R[:, 1]
        L = held_body_loads(cyc, pitch=pitch, v_world=v, omega_body=omega, wind_world=wind,
                            params=frozen)  # fmt: skip
        wings = np.concatenate([R.T @ L.mean_force_world, L.mean_moment_com_body])
        F0, F1, F2, M0, M1, M2 = body_drag(v, R, np.asarray(omega, dtype=float), np.zeros(3), mp)
        Fb = R.T @ np.array([F0, F1, F2])
        # the drag's moment about the body CoM, moved to the (cycle-mean) system CoM
        Mb = np.array([M0, M1, M2]) + np.cross(-L.com_body.mean(axis=0), Fb)
        return wings, np.concatenate([Fb, Mb])

    out: dict[str, float] = {}
    for var, step, kw in (
        ("p", RATE_STEP, lambda s: {"omega": (s, 0.0, 0.0)}),
        ("r", RATE_STEP, lambda s: {"omega": (0.0, 0.0, s)}),
        ("v", SLIP_STEP, lambda s: {"dv": s}),
    ):
        wp, bp = loads(**kw(step))
        wm, bm = loads(**kw(-step))
        for src, plus, minus in (("wings", wp, wm), ("body", bp, bm)):
            d = (plus - minus) / (2.0 * step)
            out[f"Y_{var}_{src}"] = float(d[1])
            out[f"L_{var}_{src}"] = float(d[3])
            out[f"N_{var}_{src}"] = float(d[5])
    return out


def roll_inertia(p: AerobatParams, means: dict, samples: int = 24) -> float:
    """The robot's roll inertia about its CoM, kg m^2: the angular momentum of a roll at
    0.1 rad/s (the wings carried along, body-frame x), averaged over the crank."""
    sim = Simulator(p, num_robots=2)
    out = []
    for c in np.linspace(-math.pi, math.pi, samples, endpoint=False):
        sim.reset(omega_body=[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]], crank_angle=c,
                  fdc_lengths=means["fdc"], pitch=means["pitch"], momentum_free=False)  # fmt: skip
        H = sim.angular_momentum()
        out.append((sim.rotation()[0].T @ (H[1] - H[0]))[0] / 0.1)
    return float(np.mean(out))


def roll_slip_roots(p: AerobatParams, der: dict, ixx: float) -> tuple[np.ndarray, np.ndarray]:
    """Roots (1/s) of the roll-slip model m v' = Y_v v - m g phi, I phi'' = L_p phi' + L_v v
    (phi the bank, left wing up; the lift, about the weight, tilts with it) with the held
    body's derivatives (wings and body drag), and with L_v reversed."""
    m, g = p.mass.total_mass, p.world.gravity
    yv = der["Y_v_wings"] + der["Y_v_body"]
    lp = der["L_p_wings"] + der["L_p_body"]
    lv = der["L_v_wings"] + der["L_v_body"]
    a = yv / m

    def roots(lv_: float) -> np.ndarray:
        # (I s^2 - L_p s)(s - a) + L_v g = 0
        r = np.roots([ixx, -ixx * a - lp, lp * a, lv_ * g])
        return r[np.argsort(-r.real)]

    return roots(lv), roots(-lv)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("overrides", help="JSON object of AerobatParams.as_built() overrides")
    ap.add_argument("--zp-mm", required=True, help="zero path L3b,L3c,L5a,L5b, mm")
    ap.add_argument("--kc", required=True, help="gains of eq. (8), m/rad")
    ap.add_argument("--dt", type=float, default=None, help="physics step, s (default the model's)")
    ap.add_argument("--settle", type=float, default=5.0, help="flight before linearizing, s")
    ap.add_argument("--ref-deg", type=float, default=33.0, help="pitch reference, deg")
    args = ap.parse_args()
    try:
        overrides = json.loads(args.overrides)
    except json.JSONDecodeError as e:
        raise SystemExit(f"overrides {args.overrides!r}: not JSON ({e})") from None
    if not isinstance(overrides, dict):
        raise SystemExit(f"overrides {args.overrides!r}: want a JSON object")
    if args.dt is not None:
        if not (math.isfinite(args.dt) and 0.0 < args.dt <= 0.01):
            raise SystemExit(f"--dt {args.dt!r}: valid (0, 0.01] s, dividing the 20 ms control")
        overrides = {**overrides, "sim.dt": args.dt}
    if not (math.isfinite(args.ref_deg) and -90.0 < args.ref_deg < 90.0):
        raise SystemExit(f"--ref-deg {args.ref_deg!r}: valid (-90, 90) deg")
    p = AerobatParams.as_built(**overrides)
    zp = _zero_path(_vector(args.zp_mm, 4, "--zp-mm", 1e-3, "mm"), p)
    kc = _vector(args.kc, 4, "--kc", 1.0, "m/rad")
    ref = math.radians(args.ref_deg)
    control_dt = p.pitch_control.control_dt
    layout = fq.reduced_state(p)
    t0 = time.time()
    try:
        r = fq.floquet_multipliers(zp, kc, ref, params=p, settle_s=args.settle,
                                   control_dt=control_dt)  # fmt: skip
    except ValueError as e:
        raise SystemExit(str(e)) from None
    t_fq = time.time() - t0
    figures: dict = {
        "ov": overrides,
        "zp_mm": (zp * 1e3).tolist(),
        "K": kc.tolist(),
        "dt": p.dt,
        "settle_s": r.settle_s,
        "cycle_change": r.cycle_change,
        "saturated_fraction": r.saturated_fraction,
        "n_state": layout.size,
    }
    base = Simulator(p)
    base.set_state(r.base_state[None])
    x0 = fq._reduced(base, base.rotation()[0], layout)[0]
    lat = list(r.lateral_index)
    figures["asymmetry_per_eps"] = float(np.max(np.abs(x0[lat]) / layout.eps[lat]))
    off = [float(np.max(np.abs(b * layout.eps[None, c] / layout.eps[rows, None])))
           for b, rows, c in ((r.off_diagonal()[0], lat, list(r.longitudinal_index)),
                              (r.off_diagonal()[1], list(r.longitudinal_index), lat))]  # fmt: skip
    figures["off_diagonal_per_eps"] = max(off)
    print(
        f"state {layout.size} components at dt = {p.dt * 1e3:g} ms after {r.settle_s:g} s; "
        f"base {100 * r.cycle_change:.3f} % off the cycle, {figures['asymmetry_per_eps']:.2g} "
        f"FD steps off the mirror plane; off-diagonal blocks {max(off):.2g} (FD steps)"
    )
    for block, ev, vec, idx in (
        ("longitudinal", r.longitudinal, r.longitudinal_vectors, r.longitudinal_index),
        ("lateral", r.lateral, r.lateral_vectors, r.lateral_index),
    ):
        print(f"\n{block} ({len(idx)}): |mu| = " + ", ".join(f"{abs(z):.4f}" for z in ev))
        print("  largest: " + f"{ev[0].real:.4f} {ev[0].imag:+.4f}i; eigenvector (in FD steps):")
        dom = _dominant(vec[:, 0], idx, layout)
        for d in dom:
            print(f"    {d['name']:<26} {d['rel'][0]:+.3f} {d['rel'][1]:+.3f}i")
        figures[block] = [[float(z.real), float(z.imag), float(abs(z))] for z in ev]
        figures[f"{block}_dominant"] = dom
    # the lateral mode's eigenvector in physical ratios, per rad of body-x rotation
    v = r.lateral_vectors[:, 0]
    k = [layout.names[i] for i in r.lateral_index].index("rot_x")
    v = v / v[k]
    figures["lateral_vector_per_rot_x"] = {
        layout.names[i]: [float(z.real), float(z.imag), _unit(layout.names[i]) + "/rad"]
        for i, z in zip(r.lateral_index, v, strict=True)
    }
    print("  per rad of rot_x: " + ", ".join(
        f"{layout.names[i]} {z.real:+.3g}" for i, z in zip(r.lateral_index, v, strict=True)
        if abs(z) > 1e-2))  # fmt: skip
    # and the derivatives that say why
    means = cycle_means(p, r.base_state, zp, kc, ref, control_dt)
    figures["cycle"] = {"pitch_deg": math.degrees(means["pitch"]),
                        "v_body": means["v_body"].tolist(), "fdc_mm": (means["fdc"] * 1e3).tolist(),
                        "inflow_body": means["inflow_body"].tolist()}  # fmt: skip
    print(f"\ncycle means: pitch {math.degrees(means['pitch']):.2f} deg, body velocity "
          f"(u, v, w) = {np.round(means['v_body'], 3).tolist()} m/s")  # fmt: skip
    t1 = time.time()
    der = lateral_derivatives(p, means)
    figures["lateral_derivatives"] = der
    print("lateral derivatives, body held (wings | body drag), N/(m/s), N m/(rad/s), N m/(m/s):")
    for q in ("Y", "L", "N"):
        print(
            "  "
            + "   ".join(
                f"{q}_{v} {der[f'{q}_{v}_wings']:+.3e} | {der[f'{q}_{v}_body']:+.3e}"
                for v in ("p", "r", "v")
            )
        )
    ixx = roll_inertia(p, means)
    with_lv, reversed_lv = roll_slip_roots(p, der, ixx)
    rate = math.log(abs(r.lateral[0])) / wingbeat_period(p)
    figures["roll_slip"] = {"I_xx": ixx, "roots": [[z.real, z.imag] for z in with_lv],
                            "roots_L_v_reversed": [[z.real, z.imag] for z in reversed_lv],
                            "floquet_rate": rate}  # fmt: skip
    print(
        f"roll-slip model (I_xx = {ixx:.3e} kg m^2): largest root {with_lv[0].real:+.2f} 1/s "
        f"(x{math.exp(with_lv[0].real * wingbeat_period(p)):.3f} a wingbeat) against the "
        f"lateral multiplier's {rate:+.2f} 1/s; with L_v reversed {reversed_lv[0].real:+.2f} "
        f"{reversed_lv[0].imag:+.2f}i 1/s"
    )
    figures["wall"] = {"floquet": t_fq, "derivatives": time.time() - t1}
    print(json.dumps(figures, default=str))


if __name__ == "__main__":
    main()
