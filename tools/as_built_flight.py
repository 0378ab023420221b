"""The eq. (8) closed loop on the as-built model, seen as a flight-dynamics engineer sees it
(docs/as_built_flight.md): wingbeat means over the last 2 s of a 5 s flight at 33 deg.

    python tools/as_built_flight.py --zp L3b L3c L5a L5b --gains K1 K2 K3 K4 [--set KEY=VALUE ...]

``--zp`` in mm and ``--gains`` in m/rad (a calibration point's ``l_ref_zp`` and ``K_c``);
``--set`` overrides parameters of ``AerobatParams.as_built()`` (e.g.
``feathering.stiffness_radius=0.09``). Prints the held pitch, the body-frame velocity (u
along body x, forward; w along body z, up when level; u < 0 is tail first), the path angle,
the airspeed, the angle between the mean flow at the wings (wind minus velocity plus the
induced velocity, body frame) and the chord line (body x), the sink rate and how much of the
time an FDC reference sits on the box.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import yaml

from aerobat_gym.control import pitch_law
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator


def fly(p: AerobatParams, zp, gains, duration=5.0, window=2.0, ref_deg=33.0, sample=0.02):
    """Wingbeat-mean flight figures over the last ``window`` s (see the module docstring)."""
    sim = Simulator(p)
    zp = np.asarray(zp, dtype=float)
    sim.reset(fdc_lengths=zp)
    n = round(duration / sample)
    keep = round(window / sample)
    rows = []
    on_box = 0
    for k in range(n):
        refs = pitch_law(sim.pitch(), math.radians(ref_deg), zp, gains, sim.fdc_min, sim.fdc_max)
        if k >= n - keep:
            at_end = np.isclose(refs[0], sim.fdc_min) | np.isclose(refs[0], sim.fdc_max)
            on_box += int(np.any(at_end))
        sim.step(refs, sample)
        if sim.diverged()[0]:
            return {"diverged": sim.status_reason(0)}
        if k >= n - keep:
            st = sim.named.state
            R = sim.rotation()[0]
            v_body = R.T @ st.velocity[0]
            air_body = R.T @ (np.asarray(p.world.wind_world) - st.velocity[0])
            rows.append((sim.pitch()[0], *v_body, *(air_body + st.inflow_velocity[0]),
                         *st.velocity[0]))  # fmt: skip
    a = np.array(rows).mean(axis=0)
    pitch, u, _, w, ax, _, az, vx, _, vz = a
    return {
        "pitch_deg": math.degrees(pitch),
        "u_body_m_s": u,
        "w_body_m_s": w,
        "path_angle_deg": math.degrees(math.atan2(vz, vx)),
        "airspeed_m_s": float(math.hypot(vx, vz)),
        "flow_angle_at_wings_deg": math.degrees(math.atan2(abs(az), -ax)),
        "sink_m_s": -vz,
        "forward_m_s": vx,
        "fdc_on_box": on_box / keep,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zp", nargs=4, type=float, required=True, help="zero path, mm")
    ap.add_argument("--gains", nargs=4, type=float, required=True, help="K_c, m/rad")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    over = {}
    for item in args.set:
        key, _, text = item.partition("=")
        over[key] = yaml.safe_load(text)
    p = AerobatParams.as_built(**over)
    out = fly(p, np.array(args.zp) * 1e-3, np.array(args.gains))
    for key, value in out.items():
        print(f"{key}: {value:.3f}" if isinstance(value, float) else f"{key}: {value}")


if __name__ == "__main__":
    main()
