"""The launch table of the v2 tasks: the eq. (8) closed loop flown into its limit cycle.

``python -m aerobat_gym.studies.launch`` flies the default robot (``AerobatParams()``) under
its shipped controller (``params.pitch_control``) from the documented initial state at rest
(:func:`~aerobat_gym.studies.reproduction.flights.fly`) at each reference of
:data:`REFERENCES_DEG`, flies on and records the full state at :data:`PHASES_PER_BEAT` x
:data:`BEATS` crank phases, spread evenly over the wingbeat, and writes
:data:`~aerobat_gym.envs.launch.LAUNCH_FILE` with the flights that are trimmed: in a limit
cycle (wingbeat-to-wingbeat change below 1 %, the reproduction's test,
:func:`~aerobat_gym.studies.reproduction.flight_metrics.flight_metrics`) with their mean pitch
within :data:`MAX_OFFSET_DEG` of the reference flown. Each row carries that mean pitch, its
trim: a proportional law holds a reference with an offset, so the launch for a task's reference
is the trimmed flight whose pitch is nearest it, whatever eq. (8) was asked for. It also says
which flights hold their reference in the reproduction's sense (wingbeat mean within 3 deg over
the last 2 s).

The phases: the controller samples at 50 Hz, five times per 10 Hz wingbeat, phase-locked to the
crank, so in the limit cycle its samples fall at the same five crank phases every beat. The row
of slot q of beat b is recorded b T / (P B) after the q-th sample of that beat (T the wingbeat,
P = 5, B beats): P B distinct phases T / (P B) apart, and an env that starts from one takes its
first action between two of the limit cycle's samples when b > 0.

Everything is deterministic: rerunning reproduces the table to the last bit on one machine
(tests/test_launch.py reruns it and compares).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from aerobat_gym.control import pitch_law
from aerobat_gym.envs.launch import (
    LAUNCH_FILE,
    REGENERATE,
    LaunchTable,
    params_fingerprint,
    state_fields,
)
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import Simulator
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.so3 import pitch_of, rotation_from_euler, yaw_of
from aerobat_gym.studies.reproduction.flight_metrics import flight_metrics
from aerobat_gym.studies.reproduction.flights import fly, wingbeat_period

#: References flown, deg: every degree from 24 to 60, so that the trims cover the v2 tasks'
#: references (PitchHold 33; PitchTrack 30-60) as far as the loop flies them, from below (the
#: offset of the proportional law is below the reference).
REFERENCES_DEG: tuple[float, ...] = tuple(float(d) for d in range(24, 61))
#: A flight whose mean pitch is further than this from its reference is not a trim of it
#: (another attractor, such as the 10-20 deg state below 27 deg on the v1 robot), deg.
MAX_OFFSET_DEG = 10.0
#: Time flown from rest before the hold is judged and the rows recorded, s (the hold test
#: looks at the last 2 s of it).
SETTLE_S = 5.0
#: Wingbeats recorded after it.
BEATS = 4
#: Rows per wingbeat: one per controller sample (0.1 s / 0.02 s).
PHASES_PER_BEAT = 5


def _longitudinal(state: np.ndarray) -> np.ndarray:
    """(STATE_SIZE,) the symmetric (longitudinal) part of a recorded state: position zero, yaw
    and roll zero, no lateral velocity, roll or yaw rate, or sideways inflow, the right wing's
    states (angles, rates, FDCs, linkage pose, feathering) those of the left.

    The flights are symmetric, but the lateral mode of the as-built robot is unstable (its roll
    doubles in about a wingbeat), so after seconds of flight its growth from round-off shows
    in the recorded states (tenths of a degree of roll); the rows keep the limit cycle itself,
    and the envs add the lateral perturbations they choose.
    """
    s = state.copy()
    v = it.STATE.named(s)
    R = v.R_world_body.reshape(3, 3)
    psi = float(yaw_of(R))
    c, sn = math.cos(-psi), math.sin(-psi)
    vel = v.velocity.copy()
    v.velocity = [c * vel[0] - sn * vel[1], 0.0, vel[2]]
    v.R_world_body = rotation_from_euler(pitch=float(pitch_of(R))).ravel()
    v.omega_body = [0.0, v.omega_body[1], 0.0]
    v.position = 0.0
    for name, half in (
        ("wing_angles", 2), ("wing_rates", 2), ("fdc_lengths", 4), ("fdc_rates", 4),
        ("ks_angles", 6), ("feather_angles", 2), ("feather_rates", 2),
    ):  # fmt: skip
        x = getattr(v, name)
        setattr(v, name, np.concatenate([x[:half], x[:half]]))
    for name in ("inflow_velocity", "inflow_mean_force", "inflow_sum"):
        x = getattr(v, name).copy()
        x[1] = 0.0
        setattr(v, name, x)
    return s


def make_table(
    params: AerobatParams | None = None,
    references_deg: tuple[float, ...] = REFERENCES_DEG,
    *,
    settle_s: float = SETTLE_S,
    beats: int = BEATS,
    phases_per_beat: int = PHASES_PER_BEAT,
) -> tuple[LaunchTable | None, list[dict]]:
    """Fly the closed loop at each reference and record the launch rows of those it holds.

    Args:
        params: the robot (default ``AerobatParams()``, the v2 tasks'); symmetric FDCs.
        references_deg: references to fly, deg.
        settle_s: time flown from rest before judging and recording, s (a multiple of the
            controller's period).
        beats: B, wingbeats recorded.
        phases_per_beat: P, rows per wingbeat; the wingbeat must be P controller periods.

    Returns:
        The table (None if no flight is trimmed) and one report per reference: its value,
        whether its flight is trimmed (kept) and held, its trim, the wingbeat-mean pitch range
        over the hold window and the limit-cycle time.

    Raises:
        ValueError: a wingbeat that is not ``phases_per_beat`` controller periods, or a row
            spacing T / (P B) that is not a whole number of physics steps.
    """
    p = (params or AerobatParams()).replace({"fdc.per_wing": False})
    c = p.pitch_control
    beat = wingbeat_period(p)
    ticks = round(beat / c.control_dt)
    if ticks != phases_per_beat or abs(ticks * c.control_dt - beat) > 1e-9:
        raise ValueError(
            f"phases_per_beat = {phases_per_beat} is invalid: the wingbeat ({beat} s) must be "
            f"that many controller periods ({c.control_dt} s)"
        )
    if not (isinstance(beats, int) and beats >= 1):
        raise ValueError(f"beats = {beats!r} is invalid; valid: an integer >= 1")
    spacing = beat / (phases_per_beat * beats)
    sub = round(spacing / p.dt)
    if sub < 1 or abs(sub * p.dt - spacing) > 1e-9 * spacing:
        raise ValueError(
            f"the row spacing {spacing} s (wingbeat / (phases_per_beat x beats)) must be a "
            f"multiple of the physics dt = {p.dt} s; valid: fewer beats"
        )
    refs = np.radians(np.asarray(references_deg, dtype=float))
    n = refs.size
    zp, kc = np.array(c.l_ref_zp), np.array(c.K_c)
    sim = Simulator(p, num_robots=n, parallel=False)
    flight = fly(
        np.tile(zp, (n, 1)), kc, refs, duration=settle_s, params=p, control_dt=c.control_dt, sim=sim
    )
    metrics = [flight_metrics(flight, p, i) for i in range(n)]
    cycle = np.array([fm.limit_cycle_s is not None and not fm.diverged for fm in metrics])
    rows: list[tuple[int, int, np.ndarray, np.ndarray]] = []
    for b in range(beats):
        for _q in range(phases_per_beat):
            held_refs = pitch_law(sim.pitch(), refs, zp, kc, sim.fdc_min, sim.fdc_max)
            if b:
                sim.step(held_refs, b * sub * p.dt)
            state, fdc_refs = sim.get_state(), sim.fdc_references()
            for i in range(n):
                rows.append((int(i), b, _longitudinal(state[i]), np.tile(fdc_refs[i, :4], 2)))
            rest = c.control_dt - b * sub * p.dt
            sim.step(held_refs, rest)
    rows.sort(key=lambda r: r[0])  # by reference, then in time
    pitch = it.STATE.named(np.array([r[2] for r in rows])).R_world_body
    row_pitch = pitch_of(pitch.reshape(-1, 3, 3))
    robot = np.array([r[0] for r in rows])
    # the rows' phases are evenly spread over the wingbeat: their mean is the cycle's mean
    trim = np.array([row_pitch[robot == i].mean() for i in range(n)])
    keep = cycle & ~sim.diverged() & (np.abs(trim - refs) <= math.radians(MAX_OFFSET_DEG))
    reports = [
        {
            "reference_deg": float(references_deg[i]),
            "trimmed": bool(keep[i]),
            "held": bool(keep[i] and metrics[i].held),
            "trim_deg": math.degrees(float(trim[i])),
            "hold_window_range_deg": list(metrics[i].hold_window_range_deg),
            "limit_cycle_s": metrics[i].limit_cycle_s,
        }
        for i in range(n)
    ]
    rows = [r for r in rows if keep[r[0]]]
    if not rows:
        return None, reports
    states = np.array([r[2] for r in rows])
    robots = [r[0] for r in rows]
    return (
        LaunchTable(
            states=states,
            fdc_references=np.array([r[3] for r in rows]),
            pitch_ref=refs[robots],
            pitch_trim=trim[robots],
            held=np.array([bool(reports[i]["held"]) for i in robots], dtype=np.int64),
            crank_phase=it.STATE.named(states).crank_angle.copy(),
            beat=np.array([r[1] for r in rows], dtype=np.int64),
            l_ref_zp=zp,
            K_c=kc,
            control_dt=float(c.control_dt),
            settle_s=float(settle_s),
            fingerprint=params_fingerprint(p),
            fields=state_fields(),
        ),
        reports,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog=REGENERATE,
        description="Fly the default robot's eq. (8) closed loop into its limit cycle at the "
        "v2 tasks' references and write the launch table of the references it holds.",
    )
    parser.add_argument(
        "--out", type=Path, default=LAUNCH_FILE, help=f"output file (default {LAUNCH_FILE})"
    )
    args = parser.parse_args(argv)
    table, reports = make_table()
    for r in reports:
        lo, hi = r["hold_window_range_deg"]
        what = ("held" if r["held"] else "trimmed, not held") if r["trimmed"] else "left out"
        cycle = "none" if r["limit_cycle_s"] is None else f"from {r['limit_cycle_s']:.1f} s"
        print(
            f"{r['reference_deg']:5.1f} deg: {what}; trim {r['trim_deg']:.2f} deg, wingbeat "
            f"mean {lo:.2f} .. {hi:.2f} deg over the last 2 s, limit cycle {cycle}"
        )
    if table is None:
        print("no flight is trimmed: no table written", file=sys.stderr)
        return 1
    table.save(args.out)
    trims = np.degrees(table.trims)
    print(
        f"{table.states.shape[0]} rows of {trims.size} trimmed flights, trims "
        f"{trims.min():.2f} .. {trims.max():.2f} deg -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
