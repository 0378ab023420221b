#!/usr/bin/env python3
"""The figures of docs/body_drag.md: the body drag's station convergence, terminal speeds with
the wings' lift off, and what the drag does to the shipped closed-loop 33 deg hold.

Every flight starts from the simulator's documented initial state and runs at the default step
(rigid coupling, 2.5 ms). The closed loop is eq. (8) with the shipped ``PitchControlParams``
(zero path and gains searched without drag: they are not retuned here).

Usage: python tools/body_drag_figures.py [--quick] [--dt DT] [--stations]
(about a minute each on a loaded 2-core machine)
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from aerobat_gym.params import AerobatParams, BodyDragParams
from aerobat_gym.physics import Simulator
from aerobat_gym.studies.reproduction.flight_metrics import HOLD_WINDOW_S, flight_metrics
from aerobat_gym.studies.reproduction.flights import fly

CRANK_HELD = {"crank.freq_hz": 1e-300}  # the KS still (as tests/test_dynamics.py holds it)


def drag_cases(p: AerobatParams) -> dict[str, dict]:
    """Named override sets: no drag, the presets, and the robustness scales x0.5 and x2."""
    return {
        "none": {},
        "streamlined": BodyDragParams.preset("streamlined", p.mass),
        "streamlined x0.5": BodyDragParams.preset("streamlined", p.mass, scale=0.5),
        "streamlined x2": BodyDragParams.preset("streamlined", p.mass, scale=2.0),
        "blunt": BodyDragParams.preset("blunt", p.mass),
        "blunt x0.5": BodyDragParams.preset("blunt", p.mass, scale=0.5),
        "blunt x2": BodyDragParams.preset("blunt", p.mass, scale=2.0),
    }


def station_convergence() -> None:
    """Pitch damping derivative of the midpoint stations against the continuous body, at a
    crossflow (linear) and in still air (quadratic in the rate)."""
    print("## Station convergence (fraction of the continuous body's pitch damping)")
    print("| stations | linear, crossflow | quadratic, still air |")
    print("|---|---|---|")
    for n in (1, 2, 3, 4, 6, 8, 12, 16, 32):
        x = (np.arange(n) + 0.5) / n - 0.5  # in body lengths
        lin = np.sum(x**2) / n / (1.0 / 12.0)
        quad = np.sum(np.abs(x) ** 3) / n / (1.0 / 32.0)
        print(f"| {n} | {lin:.4f} | {quad:.4f} |")
    print()


def _free_fall(p: AerobatParams, pitch: float, duration: float) -> tuple[float, float, float]:
    """(speed m/s, path angle off the body axis deg, pitch deg) at the end of a free fall."""
    sim = Simulator(p)
    sim.reset(pitch=pitch)
    sim.step(sim.fdc_nominal, duration)
    v = sim.body_velocity()[0]
    u = sim.rotation()[0].T @ v
    off = math.degrees(math.atan2(math.hypot(u[1], u[2]), u[0]))
    return float(np.linalg.norm(v)), off, math.degrees(sim.pitch()[0])


def _held_fall(p: AerobatParams, pitch: float, duration: float) -> float:
    """Speed at the end of a fall with the attitude reset after every step, m/s (exact for a
    body whose CoM is its centre; otherwise the reset adds a spurious force)."""
    sim = Simulator(p)
    sim.reset(pitch=pitch)
    R0 = sim.rotation()[0].copy()
    for _ in range(round(duration / sim.dt)):
        sim.step(sim.fdc_nominal, sim.dt)
        sim.set_motion(0, rotation=R0, omega_body=np.zeros(3))
    return float(np.linalg.norm(sim.body_velocity()[0]))


def terminal_speeds(quick: bool) -> None:
    """Wings' lift off (aero.enabled false), wings still (crank held): the hand values, a bare
    body (wings of a milligram) with its attitude held, and the robot's free fall."""
    base = AerobatParams.paper_2021()
    rho = base.aero.rho
    bare = {"mass.humerus_mass": 1e-6, "mass.radius_mass": 1e-6}
    duration = 8.0 if quick else 16.0
    print("## Terminal speeds, wings' lift off and still")
    print("| body | CdA_x m^2 | CdA_side m^2 | 20 g robot, hand: along, across m/s | "
          "bare body (10.0 g), hand: along, across | bare body, attitude held, simulated | "
          "robot free fall from nose down: speed, path off the axis, pitch | "
          "robot free fall from level |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name in ("streamlined", "blunt"):
        o = BodyDragParams.preset(name, base.mass)
        p = base.replace({"aero.enabled": False, **CRANK_HELD, **o})
        pb = p.replace(bare)
        d = p.body_drag
        hand = [math.sqrt(2 * p.mass.total_mass * 9.81 / (rho * a)) for a in (d.cda_axial, d.cda_z)]
        hand_b = [
            math.sqrt(2 * pb.mass.total_mass * 9.81 / (rho * a)) for a in (d.cda_axial, d.cda_z)
        ]
        held = [
            _held_fall(pb, pitch, 10 * v / 9.81)
            for pitch, v in zip((-0.5 * math.pi, 0.0), hand_b, strict=True)
        ]
        falls = [_free_fall(p, pitch, duration) for pitch in (-0.5 * math.pi, 0.0)]
        cells = [f"{s:.2f} m/s, {a:.1f} deg, {th:.1f} deg" for s, a, th in falls]
        print(
            f"| {name} | {d.cda_axial:.3g} | {d.cda_z:.3g} | {hand[0]:.2f}, {hand[1]:.2f} | "
            f"{hand_b[0]:.2f}, {hand_b[1]:.2f} | {held[0]:.2f}, {held[1]:.2f} | {cells[0]} | "
            f"{cells[1]} |"
        )
    print(f"(free falls of {duration:g} s)")
    print()


def hold_flights(quick: bool, dt: float | None, stations: bool) -> None:
    """The shipped closed loop at 33 deg, 5 s, with each drag case (``stations``: the two
    presets at 1-16 side-drag stations instead)."""
    base = AerobatParams.paper_2021().replace({"sim.dt": dt})
    pc = base.pitch_control
    print(f"## Shipped closed loop at {math.degrees(pc.pitch_ref):.0f} deg, 5 s, dt {base.dt} s")
    print("| body drag | held | wingbeat-mean pitch, last 2 s (deg) | transient s | swing deg | "
          "limit cycle s | forward m/s | sink m/s | body-frame (u, w) m/s | airspeed m/s | "
          "speed vs none |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    cases = drag_cases(base)
    if quick:
        cases = {k: cases[k] for k in ("none", "streamlined", "blunt")}
    if stations:
        cases = {"none": {}} | {
            f"{name}, {n} stations": {**cases[name], "body_drag.n_stations": n}
            for name in ("streamlined", "blunt")
            for n in (1, 2, 4, 8, 16)
        }
    ref_speed = None
    for name, o in cases.items():
        p = base.replace(o)
        f = fly(pc.l_ref_zp, pc.K_c, pc.pitch_ref, 5.0, params=p, record_momentum=False)
        m = flight_metrics(f, p)
        last = f.t >= f.t[-1] - HOLD_WINDOW_S
        th = f.pitch[last, 0]
        v = f.v_world[last, 0]
        ub = np.mean(np.cos(th) * v[:, 0] + np.sin(th) * v[:, 2])
        wb = np.mean(-np.sin(th) * v[:, 0] + np.cos(th) * v[:, 2])
        air = float(np.mean(np.linalg.norm(v, axis=1)))
        ref_speed = air if ref_speed is None else ref_speed
        lo, hi = m.hold_window_range_deg
        tr = "-" if m.transient_s is None else f"{m.transient_s:.2f}"
        lc = "-" if m.limit_cycle_s is None else f"{m.limit_cycle_s:.1f}"
        print(
            f"| {name} | {'yes' if m.held else 'no'} | {lo:.1f} to {hi:.1f} | {tr} | "
            f"{m.swing_deg:.1f} | {lc} | {m.forward_speed:.2f} | {m.sink_rate:.2f} | "
            f"({ub:.2f}, {wb:.2f}) | {air:.2f} | {air / ref_speed - 1:+.0%} |"
        )
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases, shorter free fall")
    ap.add_argument("--dt", type=float, default=None, help="physics step of the flights, s")
    ap.add_argument("--stations", action="store_true", help="only the hold against the stations")
    args = ap.parse_args()
    if not args.stations:
        station_convergence()
        terminal_speeds(args.quick)
    hold_flights(args.quick, args.dt, args.stations)


if __name__ == "__main__":
    main()
