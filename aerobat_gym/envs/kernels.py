"""The control step of every Aerobat task as one compiled, batched call.

Per row of the batch, :func:`control_step` runs a short pipeline of named stages, as brax's
``Env.step(state, action)`` reads:

    apply_action -> set_wind -> physics (integrate.advance) -> read_state -> termination
    -> reward_terms -> observe -> state_info -> events_due

The task is data (docs/contributing.md): constants ``tc`` (weights, limits, scales, the
observation's slots; layout :data:`TASK_CONSTANTS`) and a state per row (references, gust
schedule, previous action; layouts :data:`TASK_STATE` and :data:`TASK_COUNTERS`). The outputs
have layouts too (:data:`REWARD_TERMS`, :data:`INFO_VALUES`, :data:`STEP_CODES`), and the
termination reasons are the codes :data:`REASONS`. The env's observation, reward-term, info
and reason names all come from these declarations (:mod:`.core`), so nothing mirrors anything
by position. The Python env validates the action, draws the rare random events and the noise,
calls this once and packs ``info``.

Randomness stays with the rows' ``np.random.Generator`` s: the kernel draws nothing. The caller
draws what a step needs before the call (gust events, reference events, then the observation
noise), so row i of a batch equals a single env seeded alike; the kernel reports which rows
have an event due at their next step, so the caller looks only then.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from aerobat_gym.layout import XYZ, Codes, Field, Layout
from aerobat_gym.params import FDC_NAMES
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics import readout as ro
from aerobat_gym.physics.integrate import ST
from aerobat_gym.physics.readout import Q
from aerobat_gym.physics.so3 import bank_angle, euler_to_rotation, matmul3, pitch_angle
from aerobat_gym.physics.so3 import wrap_scalar as wrap

#: Fields of the observation, in order; ``fdc`` has one slot per FDC reference and the roll
#: fields exist only with ``hold_roll`` (:func:`observation_layout`).
OBSERVATION_FIELDS = (
    "body_z_world", "body_x_world", "omega_body", "v_body", "sin_crank", "cos_crank", "fdc",
    "pitch_ref", "pitch_error", "roll_ref", "roll_error",
)  # fmt: skip

#: Constants of one task (one vector per batch).
TASK_CONSTANTS = Layout(
    "task constants",
    [
        ("dt", 1, "s", "control period"),
        ("n_substeps", 1, "", "physics steps per control period"),
        ("w_momentum", 1, "(kg m^2/s)^-2 s^-1", "eq. 9 weight w1"),
        ("w_velocity", 1, "(m/s)^-2 s^-1", "eq. 9 weight w2"),
        ("w_attitude", 1, "rad^-2 s^-1", "eq. 9 weight w3 (pitch, and roll when held)"),
        ("w_action", 1, "s^-1", "weight of the action rate"),
        ("termination", 1, "", "1.0: a terminated episode is charged for the time it had left"),
        ("pitch_limit", 1, "rad", "terminate beyond this pitch error"),
        ("roll_limit", 1, "rad", "terminate beyond this bank (bank error when held)"),
        ("hold_roll", 1, "", "1.0: a roll reference is held"),
        ("episode", 1, "s", "episode length"),
        ("limit_rate", 1, "s^-1", "attitude cost per second at the termination limits"),
        ("gusts", 1, "", "1.0: gusts on"),
        ("noise", 1, "", "1.0: sensor noise on"),
        ("noise_attitude", 1, "rad", "attitude noise per axis"),
        ("noise_omega", 1, "rad/s", "body-rate noise"),
        ("noise_velocity", 1, "m/s", "body-velocity noise"),
        ("noise_crank", 1, "rad", "crank-angle noise"),
        ("noise_fdc", 1, "m", "FDC-length noise"),
        ("num_refs", 1, "", "4 shared FDC references or 8 per wing"),
        ("omega_scale", 1, "rad/s", "observation scale of the body rates"),
        ("velocity_scale", 1, "m/s", "observation scale of the body velocity"),
        ("box_lo", 3, "m", "position box, low corner, world", XYZ),
        ("box_hi", 3, "m", "position box, high corner, world", XYZ),
        ("action_mid", 8, "m", "middle of the action map per reference"),
        ("action_half", 8, "m", "half range of the action map per reference"),
        *(Field(f"obs_{f}", 1, "", f"first observation slot of {f!r} (-1: not observed)")
          for f in OBSERVATION_FIELDS),
    ],
)  # fmt: skip
TC = TASK_CONSTANTS.at

#: Task state of one row (float64).
TASK_STATE = Layout(
    "task state",
    [
        ("pitch_ref", 1, "rad", "pitch reference"),
        ("roll_ref", 1, "rad", "roll (bank) reference"),
        ("next_ref_time", 1, "s", "time of the next reference step (inf: none)"),
        ("gust_start", 1, "s", "start of the current or next gust (inf: none)"),
        ("gust_duration", 1, "s", "its duration"),
        ("gust_peak", 3, "m/s", "its peak wind, world", XYZ),
        ("mean_wind", 3, "m/s", "mean wind, world", XYZ),
        ("wind", 3, "m/s", "wind of the last step (or of the reset), world", XYZ),
        ("refs", 8, "m", "FDC references held (before the box clip); num_refs used"),
        ("prev_action", 8, "1", "last action, clipped; num_refs used"),
    ],
)
TS = TASK_STATE.at

#: Integer task state of one row.
TASK_COUNTERS = Layout(
    "task counters",
    [
        ("steps", 1, "", "control steps taken in the episode"),
        ("clipped_total", 1, "", "action components clipped in the episode"),
    ],
    dtype=np.int64,
)
TI = TASK_COUNTERS.at

#: Reward terms, in summation order; ``roll`` is 0 unless roll is held, and a task reports
#: only its own terms (:func:`reward_terms`).
REWARD_TERMS = Layout(
    "reward terms",
    [
        ("angular_momentum", 1, "", "-w1 |Pi|^2 dt"),
        ("velocity", 1, "", "-w2 |v_B|^2 dt"),
        ("pitch", 1, "", "-w3 (theta_ref - theta)^2 dt"),
        ("roll", 1, "", "-w3 (phi_ref - phi)^2 dt (roll held only)"),
        ("action_rate", 1, "", "-w_a mean((a_t - a_{t-1})^2) dt"),
        ("termination", 1, "", "-w3 limit^2 (T - t) on termination, else 0"),
    ],
)
RT = REWARD_TERMS.at

#: Info values of one row (float64).
INFO_VALUES = Layout(
    "info values",
    [
        ("time", 1, "s", "episode time"),
        ("pitch", 1, "rad", "unfolded pitch"),
        ("pitch_ref", 1, "rad", "pitch reference"),
        ("pitch_error", 1, "rad", "pitch_ref - pitch, wrapped"),
        ("roll", 1, "rad", "bank"),
        ("roll_ref", 1, "rad", "roll reference (roll held only)"),
        ("roll_error", 1, "rad", "roll_ref - bank, wrapped (roll held only)"),
        ("wind", 3, "m/s", "wind of the step, world", XYZ),
    ],
)
IV = INFO_VALUES.at
#: Info values a task without a roll reference does not report.
ROLL_INFO = ("roll_ref", "roll_error")

#: Integer outputs of one row.
STEP_CODES = Layout(
    "step codes",
    [
        ("action_clipped", 1, "", "action components clipped in the step"),
        ("reason", 1, "", "termination reason (REASONS)"),
    ],
    dtype=np.int64,
)
SC = STEP_CODES.at

#: Termination reasons, in priority order after ``none``. ``diverged`` is reported with the
#: simulator's status text; ``roll`` reads "roll_error" when the task holds a roll reference.
REASONS = Codes(
    "termination reason",
    [
        ("none", ""),
        ("diverged", "diverged"),
        ("position_box", "position_box"),
        ("roll", "flipped"),
        ("pitch_error", "pitch_error"),
    ],
)
RC = REASONS.at

#: Standard-normal draws of the sensor noise per row; a row draws ``fdc + num_refs`` of them.
NOISE_DRAWS = Layout(
    "noise draws",
    [
        ("attitude", 3, "1", "small body-frame rotation, per axis", XYZ),
        ("omega", 3, "1", "body rates", XYZ),
        ("velocity", 3, "1", "body velocity", XYZ),
        ("crank", 1, "1", "crank angle"),
        ("fdc", 8, "1", "FDC lengths; num_refs used"),
    ],
)
NZ = NOISE_DRAWS.at


def observation_layout(num_refs: int, hold_roll: bool) -> Layout:
    """The observation of a task with ``num_refs`` (4 or 8) FDC references.

    Units are those of the observed value before scaling; ``omega_body`` is divided by
    ``TASK_CONSTANTS.omega_scale``, ``v_body`` by ``velocity_scale`` and the FDC lengths map
    onto [-1, 1] across the box."""
    if num_refs == 4:
        fdc_names: tuple[str, ...] = FDC_NAMES
    elif num_refs == 8:
        fdc_names = tuple(f"{f}_{w}" for w in ("left", "right") for f in FDC_NAMES)
    else:
        raise ValueError(f"num_refs = {num_refs!r} is invalid; valid: 4 or 8")
    fields = [
        Field("body_z_world", 3, "1", "body z axis in world, R_world_body[:, 2]", XYZ),
        Field("body_x_world", 3, "1", "body x axis in world, R_world_body[:, 0]", XYZ),
        Field("omega_body", 3, "rad/s", "body angular velocity / omega_scale", XYZ),
        Field("v_body", 3, "m/s", "body CoM velocity, body coordinates / velocity_scale", XYZ),
        Field("sin_crank", 1, "1", "sin of the crank angle"),
        Field("cos_crank", 1, "1", "cos of the crank angle"),
        Field("fdc", num_refs, "1", "FDC lengths, 2 (l - mid) / range", fdc_names),
        Field("pitch_ref", 1, "rad", "pitch reference"),
        Field("pitch_error", 1, "rad", "pitch_ref - pitch, wrapped to (-pi, pi]"),
    ]
    if hold_roll:
        fields += [
            Field("roll_ref", 1, "rad", "roll reference"),
            Field("roll_error", 1, "rad", "roll_ref - bank, wrapped"),
        ]
    return Layout("observation", fields)


@njit(cache=True)
def apply_action(a, on, tc, row, lo, hi, ac, sim_refs):
    """Clip the action a (num_refs,) into ac, map it affinely onto the FDC box as the row's
    references (active rows only) and hand them, clipped to the box lo, hi (8,), to the
    simulator as sim_refs (8,). Returns the number of clipped components."""
    k = int(tc[TC.num_refs])
    n_clipped = 0
    for j in range(k):
        if a[j] < -1.0 or a[j] > 1.0:
            n_clipped += 1
        ac[j] = min(max(a[j], -1.0), 1.0)
        if on:
            row[TS.refs + j] = tc[TC.action_mid + j] + ac[j] * tc[TC.action_half + j]
    for j in range(8):
        sim_refs[j] = min(max(row[TS.refs + j % k], lo[j]), hi[j])
    return n_clipped


@njit(cache=True)
def set_wind(step, on, tc, row, sim_wind):
    """The row's wind for this step, world (3,) into sim_wind: the mean wind plus the 1-cosine
    gust taken at mid-step (active rows with gusts update it)."""
    if tc[TC.gusts] != 0.0 and on:
        dt = tc[TC.dt]
        t_mid = step * dt + 0.5 * dt
        s = (t_mid - row[TS.gust_start]) / row[TS.gust_duration]
        shape = 0.0
        if s >= 0.0 and s <= 1.0:
            shape = 0.5 * (1.0 - math.cos(2.0 * math.pi * min(max(s, 0.0), 1.0)))
        for j in range(3):
            row[TS.wind + j] = row[TS.mean_wind + j] + shape * row[TS.gust_peak + j]
    for j in range(3):
        sim_wind[j] = row[TS.wind + j]


@njit(cache=True)
def termination(status, q, row, tc):
    """The row's termination reason (a :data:`REASONS` code) from its simulator status and
    quantities q: divergence first, then the pitch error, the roll, the position box."""
    if status != ST.ok:
        return RC.diverged
    if abs(wrap(row[TS.pitch_ref] - q[Q.pitch])) > tc[TC.pitch_limit]:
        return RC.pitch_error
    roll = wrap(row[TS.roll_ref] - q[Q.bank]) if tc[TC.hold_roll] != 0.0 else q[Q.bank]
    if abs(roll) > tc[TC.roll_limit]:
        return RC.roll
    for j in range(3):
        p = q[Q.position + j]
        if p < tc[TC.box_lo + j] or p > tc[TC.box_hi + j]:
            return RC.position_box
    return RC.none


@njit(cache=True)
def _mean_square_difference(a, b, k):
    """mean((a - b) ** 2) over the first k values of a and b."""
    acc = 0.0
    for j in range(k):
        acc += (a[j] - b[j]) * (a[j] - b[j])
    return acc / k


@njit(cache=True)
def reward_terms(q, row, ac, tc, reason, t, terms):
    """The reward terms (REWARD_TERMS layout) into terms, at episode time t: minus the eq. 9
    integrand times dt, the action rate, and the termination charge. Returns their sum."""
    dt = tc[TC.dt]
    k = int(tc[TC.num_refs])
    e_pitch = wrap(row[TS.pitch_ref] - q[Q.pitch])
    L0, L1, L2 = q[Q.angular_momentum], q[Q.angular_momentum + 1], q[Q.angular_momentum + 2]
    v0, v1, v2 = q[Q.velocity], q[Q.velocity + 1], q[Q.velocity + 2]
    terms[RT.angular_momentum] = -tc[TC.w_momentum] * (L0 * L0 + L1 * L1 + L2 * L2) * dt
    terms[RT.velocity] = -tc[TC.w_velocity] * (v0 * v0 + v1 * v1 + v2 * v2) * dt
    terms[RT.pitch] = -tc[TC.w_attitude] * (e_pitch * e_pitch) * dt
    terms[RT.roll] = 0.0
    if tc[TC.hold_roll] != 0.0:
        e_roll = wrap(row[TS.roll_ref] - q[Q.bank])
        terms[RT.roll] = -tc[TC.w_attitude] * (e_roll * e_roll) * dt
    prev = row[TS.prev_action : TS.prev_action + k]
    terms[RT.action_rate] = -tc[TC.w_action] * _mean_square_difference(ac, prev, k) * dt
    charge = tc[TC.termination] != 0.0 and reason != RC.none
    remaining = max(tc[TC.episode] - t, 0.0)
    terms[RT.termination] = -tc[TC.limit_rate] * remaining if charge else 0.0
    total = 0.0
    for j in range(terms.shape[0]):
        total = total + terms[j]
    return total


@njit(cache=True, inline="always")
def _put(obs, slot, offset, value):
    """obs[slot + offset] = value for an observed field (slot >= 0). Inlined: its callers pass
    literal offsets, which would compile one copy per offset."""
    if slot >= 0.0:
        obs[int(slot) + offset] = value


@njit(cache=True)
def observe(q, row, tc, noisy, z, obs, low, high, R3):
    """Observation of one row into obs (D,) float32 from its quantities q, in the task's
    observation layout (its slots are ``tc[TC.obs_*]``), clipped into [low, high]. With
    ``noisy``, z holds the standard-normal draws (NOISE_DRAWS layout); R3 (3, 3, 3) scratch."""
    k = int(tc[TC.num_refs])
    R = R3[0]
    for a in range(3):
        for b in range(3):
            R[a, b] = q[Q.R_world_body + 3 * a + b]
    w0, w1, w2 = q[Q.omega_body], q[Q.omega_body + 1], q[Q.omega_body + 2]
    v0, v1, v2 = q[Q.velocity], q[Q.velocity + 1], q[Q.velocity + 2]
    # body-frame velocity R^T v
    vb0 = R[0, 0] * v0 + R[1, 0] * v1 + R[2, 0] * v2
    vb1 = R[0, 1] * v0 + R[1, 1] * v1 + R[2, 1] * v2
    vb2 = R[0, 2] * v0 + R[1, 2] * v1 + R[2, 2] * v2
    crank = q[Q.crank_angle]
    fdc_noise = 0.0
    if noisy:
        E, Rn = R3[1], R3[2]
        att = tc[TC.noise_attitude]
        euler_to_rotation(att * z[NZ.attitude], att * z[NZ.attitude + 1],
                          att * z[NZ.attitude + 2], E)  # fmt: skip
        matmul3(R, E, Rn)
        R[:, :] = Rn
        w0 += tc[TC.noise_omega] * z[NZ.omega]
        w1 += tc[TC.noise_omega] * z[NZ.omega + 1]
        w2 += tc[TC.noise_omega] * z[NZ.omega + 2]
        vb0 += tc[TC.noise_velocity] * z[NZ.velocity]
        vb1 += tc[TC.noise_velocity] * z[NZ.velocity + 1]
        vb2 += tc[TC.noise_velocity] * z[NZ.velocity + 2]
        crank += tc[TC.noise_crank] * z[NZ.crank]
        fdc_noise = tc[TC.noise_fdc]
    ws, vs = tc[TC.omega_scale], tc[TC.velocity_scale]
    for c in range(3):
        _put(obs, tc[TC.obs_body_z_world], c, R[c, 2])
        _put(obs, tc[TC.obs_body_x_world], c, R[c, 0])
    _put(obs, tc[TC.obs_omega_body], 0, w0 / ws)
    _put(obs, tc[TC.obs_omega_body], 1, w1 / ws)
    _put(obs, tc[TC.obs_omega_body], 2, w2 / ws)
    _put(obs, tc[TC.obs_v_body], 0, vb0 / vs)
    _put(obs, tc[TC.obs_v_body], 1, vb1 / vs)
    _put(obs, tc[TC.obs_v_body], 2, vb2 / vs)
    _put(obs, tc[TC.obs_sin_crank], 0, math.sin(crank))
    _put(obs, tc[TC.obs_cos_crank], 0, math.cos(crank))
    for j in range(k):
        length = q[Q.fdc_lengths + j]
        if noisy:
            length += fdc_noise * z[NZ.fdc + j]
        _put(obs, tc[TC.obs_fdc], j, (length - tc[TC.action_mid + j]) / tc[TC.action_half + j])
    pitch_ref = row[TS.pitch_ref]
    _put(obs, tc[TC.obs_pitch_ref], 0, pitch_ref)
    _put(obs, tc[TC.obs_pitch_error], 0, wrap(pitch_ref - pitch_angle(R)))
    roll_ref = row[TS.roll_ref]
    _put(obs, tc[TC.obs_roll_ref], 0, roll_ref)
    _put(obs, tc[TC.obs_roll_error], 0, wrap(roll_ref - bank_angle(R)))
    for c in range(obs.shape[0]):
        obs[c] = min(max(obs[c], low[c]), high[c])


@njit(cache=True)
def state_info(q, row, steps, tc, info):
    """The info values of one row (INFO_VALUES layout) from its quantities q."""
    info[IV.time] = steps * tc[TC.dt]
    pitch = q[Q.pitch]
    info[IV.pitch] = pitch
    info[IV.pitch_ref] = row[TS.pitch_ref]
    info[IV.pitch_error] = wrap(row[TS.pitch_ref] - pitch)
    info[IV.roll] = q[Q.bank]
    info[IV.roll_ref] = row[TS.roll_ref]
    info[IV.roll_error] = wrap(row[TS.roll_ref] - q[Q.bank])
    for j in range(3):
        info[IV.wind + j] = row[TS.wind + j]


@njit(cache=True)
def events_due(row, steps, tc):
    """Whether the row has an event at its next step: the gust ends before the next mid-step,
    or the next reference time falls by the next step's end (the caller draws them then)."""
    dt = tc[TC.dt]
    t_next_mid = steps * dt + 0.5 * dt
    gust_over = tc[TC.gusts] != 0.0 and t_next_mid > row[TS.gust_start] + row[TS.gust_duration]
    return gust_over or (steps + 1) * dt >= row[TS.next_ref_time] - 1e-12


@njit(cache=True, inline="always")
def _row_step(i, sa, actions, active, noise, ts, ti, tc, low, high, obs, reward, terminated,
              terms, info, codes, due, ws, sc, last_good, q, ac, R):  # fmt: skip
    """One row of :func:`control_step`: the pipeline of the module docstring."""
    (state, sim_refs, sim_wind, kin, lo, hi, g, mp, elements, status) = sa
    row = ts[i]
    on = active[i]
    n_clipped = apply_action(actions[i], on, tc, row, lo, hi, ac, sim_refs[i])
    set_wind(ti[i, TI.steps], on, tc, row, sim_wind[i])
    if status[i] == ST.ok:
        status[i] = it.advance(state[i], sim_refs[i], sim_wind[i], int(tc[TC.n_substeps]),
                               kin[i], lo, hi, g, mp[i], elements, ws, sc, last_good)  # fmt: skip
    if on:
        ti[i, TI.steps] += 1
    steps = ti[i, TI.steps]
    ro.read_state(state[i], g, mp[i], q, np.bool_(True), ws)
    reason = termination(status[i], q, row, tc)
    reward[i] = reward_terms(q, row, ac, tc, reason, steps * tc[TC.dt], terms[i])
    terminated[i] = reason != RC.none
    codes[i, SC.reason] = reason
    codes[i, SC.action_clipped] = n_clipped
    if on:
        k = int(tc[TC.num_refs])
        for j in range(k):
            row[TS.prev_action + j] = ac[j]
        ti[i, TI.clipped_total] += n_clipped
    observe(q, row, tc, on and tc[TC.noise] != 0.0, noise[i], obs[i], low, high, R)
    state_info(q, row, steps, tc, info[i])
    due[i] = events_due(row, steps, tc)


@njit(cache=True, inline="always")
def _rows_step(start, stop, sa, actions, active, noise, ts, ti, tc, low, high, obs, reward,
               terminated, terms, info, codes, due):  # fmt: skip
    """:func:`_row_step` for the rows start..stop-1 with their own scratch. Inlined into the
    serial and the parallel kernel: compiled on its own, this loop would re-emit the machine
    code of the whole step once more (docs/benchmarks.md, "Compile time")."""
    ws = it.make_workspace()
    sc = it.make_stage_scratch()
    last_good = np.empty(it.STATE_SIZE)
    q = np.empty(ro.Q_SIZE)
    ac = np.empty(8)
    R = np.empty((3, 3, 3))
    for i in range(start, stop):
        _row_step(i, sa, actions, active, noise, ts, ti, tc, low, high, obs, reward, terminated,
                  terms, info, codes, due, ws, sc, last_good, q, ac, R)  # fmt: skip


@njit(cache=True)
def control_step(sa, actions, active, noise, ts, ti, tc, low, high, obs, reward, terminated,
                 terms, info, codes, due):  # fmt: skip
    """One control period of every row, in place (see the module docstring).

    Args:
        sa: the simulator's :class:`~aerobat_gym.physics.simulator.KernelArrays`.
        actions: (N, num_refs) float64, finite (inactive rows: anything finite).
        active: (N,) bool, rows whose episode steps (the others are advanced, draw nothing,
            keep their references and previous action, and their outputs are meaningless).
        noise: (N, >= NZ.fdc + num_refs) standard-normal draws for the active rows (read only
            with sensor noise).
        ts: (N, TASK_STATE.size) float; ti: (N, TASK_COUNTERS.size) int64; tc:
            (TASK_CONSTANTS.size,) constants.
        low, high: (D,) float32 observation bounds.
        obs (N, D) float32, reward (N,), terminated (N,) bool, terms (N, REWARD_TERMS.size),
        info (N, INFO_VALUES.size), codes (N, STEP_CODES.size) int64, due (N,) bool: outputs.
    """
    _rows_step(0, ts.shape[0], sa, actions, active, noise, ts, ti, tc, low, high, obs, reward,
               terminated, terms, info, codes, due)  # fmt: skip


@njit(cache=True, parallel=True)
def control_step_parallel(sa, actions, active, noise, ts, ti, tc, low, high, obs, reward,
                          terminated, terms, info, codes, due, chunks):  # fmt: skip
    """:func:`control_step` with the rows split into ``chunks`` contiguous chunks spread over
    numba's thread pool (each with its own scratch)."""
    n = ts.shape[0]
    chunks = max(1, min(n, chunks))
    for c in prange(chunks):
        _rows_step(c * n // chunks, (c + 1) * n // chunks, sa, actions, active, noise, ts, ti,
                   tc, low, high, obs, reward, terminated, terms, info, codes, due)  # fmt: skip


@njit(cache=True)
def observe_rows(sa, rows, noisy, noise, ts, ti, tc, low, high, obs, info):
    """Observations and info values of rows (M,) after a reset: obs (M, D), info (M,
    INFO_VALUES.size), noise (M, >= NZ.fdc + num_refs) read when ``noisy``."""
    (state, _, _, _, _, _, g, mp, _, _) = sa
    ws = it.make_workspace()
    q = np.empty(ro.Q_SIZE)
    R = np.empty((3, 3, 3))
    for j in range(rows.shape[0]):
        i = rows[j]
        ro.read_state(state[i], g, mp[i], q, np.bool_(False), ws)
        observe(q, ts[i], tc, noisy, noise[j], obs[j], low, high, R)
        state_info(q, ts[i], ti[i, TI.steps], tc, info[j])
