"""The numbers of docs/flight_physics.md's "Why the open loop cannot drift slowly" and its trim
paragraph, on the v1 robot.

    python tools/open_loop_argument.py

Prints, at the v1 robot's shipped zero path (``AerobatParams.paper_2021().pitch_control``), body
held level in hover (360 crank samples): the lift, the nose-up moment about the system CoM, and
the pitch damping c_q = -dM_y/dq (central difference at q = +-0.5 rad/s); the terminal pitch
rate |d| L / c_q they imply and the balance below which the drift would stay under 90 deg in 2
s. Then the open-loop flight at the zero path (``studies.reproduction.fly``, 5 s): when the
pitch first passes 90 deg, its peak, and the wingbeat-mean pitch each second. Then, at the
closed loop's operating point (the last wingbeat's mean FDC lengths, pitch, forward and vertical
speed), the pitch at which each cycle-mean load of the trim map (lift = weight, F_x = 0, M = 0)
vanishes at that speed, with the body held.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from aerobat_gym.metrics import wingbeat_mean
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics.loads import held_body_loads, wing_cycle
from aerobat_gym.studies.reproduction import flight_metrics, fly, samples_per_beat


def main() -> None:
    p = AerobatParams.paper_2021()
    d = p.mass.balance
    weight = p.mass.total_mass * p.world.gravity
    zp = np.array(p.pitch_control.l_ref_zp)
    cyc = wing_cycle(zp, p, 360)
    hover = held_body_loads(cyc, params=p)
    m = [held_body_loads(cyc, omega_body=(0.0, q, 0.0), params=p).mean_moment_com_body[1]
         for q in (-0.5, 0.5)]  # fmt: skip
    c_q = -(m[1] - m[0])  # -dM_y/dq per rad/s (q = +-0.5 rad/s), > 0 damps
    lift, nose_up = hover.lift, hover.pitch_moment_nose_up
    rate = abs(nose_up) / c_q
    slow = 0.5 * math.pi / 2.0
    print(f"balance {d * 1e3:+.1f} mm, weight {weight * 1e3:.1f} mN")
    print(f"zero path: lift {lift * 1e3:.1f} mN ({lift / weight:.3f} of the weight), nose-up "
          f"moment about the CoM {nose_up * 1e3:+.2f} mN m (|d| L = {abs(d) * lift * 1e3:.2f}), "
          f"pitch damping c_q {c_q * 1e3:.3f} mN m per rad/s")  # fmt: skip
    print(f"terminal pitch rate |M| / c_q = {rate:.1f} rad/s ({math.degrees(rate):.0f} deg/s); "
          f"90 deg in 2 s needs under {slow:.3f} rad/s, i.e. |d| under "
          f"{slow * c_q / lift * 1e3:.2f} mm at this lift and damping")  # fmt: skip
    fl = fly(zp, None, None, 5.0, params=p)
    t, pitch = fl.t, np.degrees(fl.pitch[:, 0])
    cross = t[np.argmax(pitch > 90.0)] if np.any(pitch > 90.0) else math.nan
    k = int(np.argmax(pitch))
    spb = samples_per_beat(p)
    mean = wingbeat_mean(pitch, spb)
    each = ", ".join(f"{s:g} s {mean[round(s / (t[1] - t[0]))]:.1f}" for s in (1, 2, 3, 4, 5))
    print(f"open loop at the zero path: passes 90 deg at {cross:.3f} s, peaks at {pitch[k]:.1f} "
          f"deg at {t[k]:.3f} s; wingbeat-mean pitch (deg) at {each}")  # fmt: skip
    om = flight_metrics(fl, p)
    lo, hi = om.hold_window_range_deg
    print(f"  last 2 s: wingbeat-mean pitch {lo:.1f} to {hi:.1f} deg, final change "
          f"{100 * om.final_change:.2g} %, final velocity (x, z) {om.final_velocity[0]:.2f}, "
          f"{om.final_velocity[2]:.2f} m/s")  # fmt: skip
    cl = fly(zp, p.pitch_control.K_c, p.pitch_control.pitch_ref, 5.0, params=p)
    cm = flight_metrics(cl, p)
    fdc_op = cl.fdc[-spb:, 0].mean(axis=0)
    th_op = float(np.mean(np.degrees(cl.pitch[-spb:, 0])))
    vx, vz = float(cm.final_velocity[0]), float(cm.final_velocity[2])
    op_cycle = wing_cycle(fdc_op, p, 36)

    def loads(th_deg: float):
        lo_ = held_body_loads(op_cycle, pitch=math.radians(th_deg), v_world=(vx, 0.0, vz), params=p)
        f = lo_.mean_force_world
        return f[2] - weight, f[0], lo_.pitch_moment_nose_up

    print(
        f"closed loop's operating point: pitch {th_op:.2f} deg, (v_x, v_z) = ({vx:.2f}, {vz:.2f})"
        f" m/s, mean FDC lengths " + ", ".join(f"{v * 1e3:.2f}" for v in fdc_op) + " mm"
    )
    at = loads(th_op)
    print(f"  held there: lift - weight {at[0] * 1e3:+.1f} mN, F_x {at[1] * 1e3:+.1f} mN, "
          f"nose-up moment {at[2] * 1e3:+.2f} mN m")  # fmt: skip
    grid = np.arange(0.0, 60.01, 2.5)
    for i, name in enumerate(("lift = weight", "F_x = 0", "M = 0")):

        def load(th: float, i: int = i) -> float:
            return loads(th)[i]

        vals = np.array([load(th) for th in grid])
        brackets = zip(grid[:-1], grid[1:], vals[:-1], vals[1:], strict=True)
        roots = [brentq(load, a, b) for a, b, fa, fb in brackets if fa * fb < 0]
        found = ", ".join(f"{r:.1f}" for r in roots) or "none"
        print(f"  {name} at this speed: pitch {found} deg (0-60 deg)")


if __name__ == "__main__":
    main()
