"""The eq. (8) closed loop on the as-built model, seen as a flight-dynamics engineer sees it
(docs/as_built_flight.md): means over the last 2 s of a 5 s flight at 33 deg.

    python tools/as_built_flight.py --zp L3b L3c L5a L5b --gains K1 K2 K3 K4 [--set KEY=VALUE ...]

``--zp`` in mm and ``--gains`` in m/rad (a calibration point's ``l_ref_zp`` and ``K_c``);
``--set`` overrides parameters of ``AerobatParams.as_built()`` (e.g.
``feathering.stiffness_radius=0.09``).

The flight is the reproduction's (``aerobat_gym.studies.reproduction.fly``, recorded every
5 ms) and every figure comes from its ``flight_metrics``, the function the calibration's
targets use, so the two report the same numbers. Prints the held pitch, the body-frame
velocity (u along body x, forward; w along body z, up when level; u < 0 is tail first), the
path angle, the airspeed, the angle between the mean flow at the wings (wind minus velocity
plus the induced velocity, body frame) and the chord line (body x), the sink rate over the
last 2 s and over the last wingbeat (the calibration tables' "sink"), and how much of the time
an FDC reference sits on the box.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import yaml

from aerobat_gym.params import AerobatParams
from aerobat_gym.studies.reproduction import flight_metrics, fly


def flight_figures(p: AerobatParams, zp, gains, duration=5.0, ref_deg=33.0) -> dict:
    """The module docstring's figures of one closed-loop flight.

    Args:
        p: model parameters.
        zp: (4,) zero path, m.
        gains: (4,) K_c, m/rad.
        duration: flight length, s (the means take its last 2 s).
        ref_deg: pitch reference, deg.

    Returns:
        name -> value (deg, m/s or a fraction); ``{"diverged": True}`` if the flight diverged.
    """
    fl = fly(np.asarray(zp, float), np.asarray(gains, float), math.radians(ref_deg), duration,
             params=p, record_momentum=False)  # fmt: skip
    m = flight_metrics(fl, p)
    if m.diverged:
        return {"diverged": True}
    vx, _, vz = m.window_velocity
    u, _, w = m.window_velocity_body
    return {
        "pitch_deg": m.window_pitch_deg,
        "u_body_m_s": float(u),
        "w_body_m_s": float(w),
        "path_angle_deg": math.degrees(math.atan2(vz, vx)),
        "airspeed_m_s": math.hypot(vx, vz),
        "flow_angle_at_wings_deg": m.flow_angle_deg,
        "sink_m_s": m.window_sink_rate,
        "sink_last_wingbeat_m_s": m.sink_rate,
        "forward_m_s": float(vx),
        "fdc_on_box": m.fdc_on_box_fraction,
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
    out = flight_figures(p, np.array(args.zp) * 1e-3, np.array(args.gains))
    for key, value in out.items():
        print(f"{key}: {value:.3f}" if isinstance(value, float) else f"{key}: {value}")


if __name__ == "__main__":
    main()
