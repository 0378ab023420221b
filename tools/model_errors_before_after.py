"""Before/after figures of the first model's errors (docs/flight_physics.md), from one script
that runs both on the first model's code (the commit that page names) and on this checkout.

    python tools/model_errors_before_after.py            # this checkout's v1 robot
    python tools/model_errors_before_after.py --lab      # this physics, the old geometry
    PYTHONPATH=<checkout of the first model> python tools/model_errors_before_after.py

``--lab`` runs this checkout on ``AerobatParams.lab_configuration()`` (the first model's
planform and KS plane), which separates the fixes of the physics from the planform and balance.

Prints one JSON object. Every quantity uses only the public Python API both versions share
(evaluate_aero, solve_linkage/solve_cycle, Simulator), with the body held for the cycle means.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

import aerobat_gym
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics.aero import evaluate_aero
from aerobat_gym.physics.linkage import solve_cycle, solve_linkage

# the first model's code has no presets: its defaults are its robot
_V1 = getattr(AerobatParams, "paper_2021", AerobatParams)
P = AerobatParams.lab_configuration() if "--lab" in sys.argv[1:] else _V1()
N = 72


def _forces(res):
    return (
        getattr(res, "element_forces_body", None)
        if hasattr(res, "element_forces_body")
        else res.strip_forces_body
    )


def cycle(params):
    lens = np.array(params.linkage.fdc_nominal)
    cyc = solve_cycle(lens, params, N)
    out = []
    for k in range(N):
        s = solve_linkage(
            cyc.crank[k], lens, params, crank_rate=params.crank.omega_ref, guess=cyc.angles[k]
        )
        out.append(((s.humerus, s.radius) * 2, (s.rates[2], s.rates[3]) * 2))
    return out, lens


def ks_plane_x(params):
    return (
        getattr(params, "ks_plane_x", None)
        if hasattr(params, "ks_plane_x")
        else params.linkage.offset_x
    )


def com_x(params):
    m = params.mass
    wings = 2 * (m.humerus_mass + m.radius_mass)
    return wings * ks_plane_x(params) / m.total_mass


def cycle_loads(params, kin, lens, v=(0.0, 0.0, 0.0), om=(0.0, 0.0, 0.0)):
    """Cycle-mean world force (3,) and body-y moment about the body origin and about the
    system CoM's body-x position (the wings' height offsets average out to first order)."""
    f = np.zeros(3)
    my_origin = 0.0
    l3c = np.full(2, lens[1])
    for ang, rate in kin:
        a = evaluate_aero(
            ang, rate, fdc_l3c=l3c, v_world=v, omega_body=om, wind_world=np.zeros(3), params=params
        )
        f += a.force_body
        my_origin += a.moment_body[1]
    f, my_origin = f / N, my_origin / N
    # about a point at body x = xc: M_c = M_o - (xc e_x) x F  ->  M_y,c = M_y,o + xc F_z
    my_com = my_origin + com_x(params) * f[2]
    return f, my_origin, my_com


def main():
    kin, lens = cycle(P)
    out = {
        "version": aerobat_gym.__version__,
        "ks_plane_x_mm": ks_plane_x(P) * 1e3,
        "com_x_mm": com_x(P) * 1e3,
    }
    f0, mo0, mc0 = cycle_loads(P, kin, lens)
    out["hover_lift_mN"] = f0[2] * 1e3
    out["pitch_moment_nose_up_about_body_origin_mNm"] = -mo0 * 1e3
    out["pitch_moment_nose_up_about_system_com_mNm"] = -mc0 * 1e3
    # 1. continuity at alpha = 90 deg: chordwise force across a sign flip of the chordwise flow
    jump = []
    for eps in (1e-3, 1e-6):
        a = _forces(evaluate_aero(np.zeros(4), wind_world=[eps, 0.0, -3.0], params=P))
        b = _forces(evaluate_aero(np.zeros(4), wind_world=[-eps, 0.0, -3.0], params=P))
        jump.append(float(np.max(np.abs(a - b))))
    out["force_jump_across_alpha90_N_at_eps_1e-3_1e-6"] = jump
    # 2. damping derivatives (body held in hover, cycle means)
    _, _, mcp = cycle_loads(P, kin, lens, om=(0.0, 0.5, 0.0))
    _, _, mcm = cycle_loads(P, kin, lens, om=(0.0, -0.5, 0.0))
    out["pitch_damping_dMy_dq_mNm_per_rad_s_about_com"] = (mcp - mcm) * 1e3
    fs, _, _ = cycle_loads(P, kin, lens, v=(0.5, 0.0, 0.0))
    out["surge_dFx_per_0p5_m_s_mN"] = (fs[0] - f0[0]) * 1e3
    # 3. the documented start's angular momentum
    sim = Simulator(P)
    sim.reset()
    out["coupling"] = getattr(P.coupling, "model", "spring")
    out["documented_start_angular_momentum_kg_m2_s"] = sim.angular_momentum()[0].tolist()
    # 4. open loop at nominal from the documented start: unwrapped pitch
    th = []
    for _ in range(400):
        sim.step(sim.fdc_nominal, 0.005)
        R = sim.rotation()[0]
        th.append(math.atan2(R[2, 0], R[0, 0]))
    th = np.unwrap(th)
    out["open_loop_unwrapped_pitch_deg_at_0p5_1_2_s"] = np.degrees(th[[99, 199, 399]]).tolist()
    out["open_loop_mean_pitch_rate_deg_s_over_2_s"] = math.degrees(th[-1] / 2.0)
    out["open_loop_swing_last_wingbeat_deg"] = math.degrees(float(np.ptp(th[-20:])))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
