"""Launch states: the v2 tasks' episodes start in flight, from the eq. (8) closed loop's limit
cycle (a hand launch into trimmed flight), not at rest.

The launch table (``aerobat_gym/envs/data/launch_states.npz``, shipped in the wheel) holds,
for each pitch reference the default robot's eq. (8) controller holds, full simulator states
(``Simulator.get_state()``: body, wings, linkage, FDCs, the plates' feathering, the inflow)
recorded in its limit cycle at crank phases spread over the wingbeat and kept to their
symmetric (longitudinal) part: position, yaw, roll and the lateral speeds zero, the right wing
as the left (the as-built robot's lateral mode is unstable, and round-off grows in it over
seconds of flight), beside the FDC references held at that instant. It is made by::

    python -m aerobat_gym.studies.launch

which flies the closed loop, keeps the references it holds and writes the table with the
parameters' fingerprint and the controller's values it was made with
(:mod:`aerobat_gym.studies.launch`); tests/test_launch.py fails when they no longer match the
default robot, so a new calibration means rerunning that command.

A flight start (:func:`flight_states`) takes a row of the trimmed flight nearest the episode's
reference, drawn uniformly from the episode's generator, and spreads it by the task's
initial-state noise times :data:`FLIGHT_NOISE_SCALE`.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerobat_gym._files import load_npz
from aerobat_gym.params import AerobatParams
from aerobat_gym.physics import integrate as it
from aerobat_gym.physics.simulator import InitialStateNoise
from aerobat_gym.physics.so3 import pitch_of, roll_of, rotation_from_euler, yaw_of

#: The shipped launch table.
LAUNCH_FILE = Path(__file__).resolve().parent / "data" / "launch_states.npz"
#: The command that regenerates it.
REGENERATE = "python -m aerobat_gym.studies.launch"
#: A flight start spreads its launch row by the task's initial-state noise times this: half
#: the start-from-rest spread (PitchHold: +-5 deg of pitch, +-2.5 deg of roll, +-0.25 rad/s,
#: +-0.1 m/s per axis; AttitudeHold's roll +-10 deg). The within-wingbeat swing of the limit
#: cycle is already about 20 deg of pitch and several rad/s, so the whole rest spread on top
#: of it makes a random state more than a perturbed flight [ours].
FLIGHT_NOISE_SCALE = 0.5


class LaunchTableError(ValueError):
    """A launch table that is missing, corrupt or of another state layout."""


def params_fingerprint(params: AerobatParams) -> str:
    """SHA-256 hex digest of the parameters (``to_dict`` as sorted JSON; floats at full
    precision), with ``fdc.per_wing`` off: the FDC mode does not change a symmetric flight."""
    p = params.replace({"fdc.per_wing": False})
    text = json.dumps(p.to_dict(), sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def state_fields() -> tuple[str, ...]:
    """The packed state's layout as ``"name:size"`` strings (``integrate.STATE``)."""
    return tuple(f"{f.name}:{f.size}" for f in it.STATE.fields)


@dataclass(frozen=True)
class LaunchTable:
    """Recorded limit-cycle states of the eq. (8) closed loop, R rows over P references.

    Attributes:
        states: (R, STATE_SIZE) packed simulator states, symmetric: position, yaw, roll and
            lateral speeds zero, the right wing's states the left's.
        fdc_references: (R, 8) FDC references held at each state, m (left wing then right).
        pitch_ref: (R,) the reference eq. (8) was flown at for each row, rad.
        pitch_trim: (R,) the trimmed flight's pitch of each row: the mean pitch of its
            flight over the recorded phases (evenly spread over the wingbeat), rad. A
            proportional law leaves an offset, so it differs from ``pitch_ref``; the envs pick
            rows by it.
        held: (R,) 1 where the flight holds its reference (wingbeat mean within 3 deg over
            the hold window, the reproduction's test), else 0 (a limit cycle off it).
        crank_phase: (R,) crank angle of each row, rad in [-pi, pi).
        beat: (R,) the wingbeat of the recording window each row comes from.
        l_ref_zp: (4,) the controller's zero path it was made with, m.
        K_c: (4,) its gains, m/rad.
        control_dt: its sample time, s.
        settle_s: time flown from rest before recording, s.
        fingerprint: :func:`params_fingerprint` of the robot flown.
        fields: :func:`state_fields` of the layout the states are packed in.
    """

    states: np.ndarray
    fdc_references: np.ndarray
    pitch_ref: np.ndarray
    pitch_trim: np.ndarray
    held: np.ndarray
    crank_phase: np.ndarray
    beat: np.ndarray
    l_ref_zp: np.ndarray
    K_c: np.ndarray
    control_dt: float
    settle_s: float
    fingerprint: str
    fields: tuple[str, ...]

    @property
    def trims(self) -> np.ndarray:
        """(P,) the distinct trimmed pitches of the table, rad, ascending."""
        return np.unique(self.pitch_trim)

    def rows_near(self, pitch_ref: float) -> np.ndarray:
        """Indices of the rows of the flight whose trimmed pitch is nearest ``pitch_ref``
        (rad); a tie takes the lower one."""
        trims = self.trims
        nearest = trims[int(np.argmin(np.abs(trims - pitch_ref)))]
        return np.flatnonzero(self.pitch_trim == nearest)

    def save(self, path: str | Path) -> None:
        """Write the table as a compressed ``.npz`` (plain arrays and strings: no pickle)."""
        np.savez_compressed(
            path,
            states=self.states,
            fdc_references=self.fdc_references,
            pitch_ref=self.pitch_ref,
            pitch_trim=self.pitch_trim,
            held=self.held,
            crank_phase=self.crank_phase,
            beat=self.beat,
            l_ref_zp=self.l_ref_zp,
            K_c=self.K_c,
            control_dt=np.float64(self.control_dt),
            settle_s=np.float64(self.settle_s),
            fingerprint=np.str_(self.fingerprint),
            fields=np.array(self.fields),
        )

    @classmethod
    def load(cls, path: str | Path = LAUNCH_FILE) -> LaunchTable:
        """The table in ``path`` (default the shipped one), every member checked.

        Raises:
            LaunchTableError: the file is missing, not an npz, needs pickle, lacks a member,
                has a member of the wrong shape or a non-finite value, or was packed in
                another state layout; the message names the file, the member and the
                command that regenerates the table.
        """
        where = f"launch table {path}"
        again = f"; regenerate it with `{REGENERATE}`"
        data = load_npz(
            Path(path), where, max_array_bytes=64 * 2**20, kind="a launch table",
            error=LaunchTableError,
        )  # fmt: skip
        need = {
            "states": 2, "fdc_references": 2, "pitch_ref": 1, "pitch_trim": 1, "held": 1,
            "crank_phase": 1, "beat": 1,
            "l_ref_zp": 1, "K_c": 1, "control_dt": 0, "settle_s": 0, "fingerprint": 0,
            "fields": 1,
        }  # fmt: skip
        missing = sorted(set(need) - set(data))
        if missing:
            raise LaunchTableError(f"{where} lacks {missing}{again}")
        fields = tuple(str(f) for f in data["fields"].tolist())
        if data["fields"].dtype.kind != "U" or fields != state_fields():
            raise LaunchTableError(
                f"{where} was packed in another state layout ({list(fields)}; this version's: "
                f"{list(state_fields())}){again}"
            )
        n = data["states"].shape[0] if data["states"].ndim == 2 else -1
        shapes = {
            "states": (n, it.STATE_SIZE), "fdc_references": (n, 8), "pitch_ref": (n,),
            "pitch_trim": (n,), "held": (n,), "crank_phase": (n,), "beat": (n,),
            "l_ref_zp": (4,), "K_c": (4,), "control_dt": (), "settle_s": (),
        }  # fmt: skip
        for name, shape in shapes.items():
            a = data[name]
            if n < 1 or a.shape != shape or a.dtype.kind not in "fiu":
                raise LaunchTableError(
                    f"{where}: member {name!r} has shape {a.shape} of {a.dtype}; valid: "
                    f"numbers of shape {shape}"
                    + (" with at least one row" if n < 1 else "")
                    + again
                )
            if not np.isfinite(a).all():
                raise LaunchTableError(f"{where}: member {name!r} is not finite{again}")
        if data["fingerprint"].dtype.kind != "U":
            raise LaunchTableError(f"{where}: member 'fingerprint' is not text{again}")
        return cls(
            states=data["states"].astype(float),
            fdc_references=data["fdc_references"].astype(float),
            pitch_ref=data["pitch_ref"].astype(float),
            pitch_trim=data["pitch_trim"].astype(float),
            held=data["held"].astype(np.int64),
            crank_phase=data["crank_phase"].astype(float),
            beat=data["beat"].astype(np.int64),
            l_ref_zp=data["l_ref_zp"].astype(float),
            K_c=data["K_c"].astype(float),
            control_dt=float(data["control_dt"]),
            settle_s=float(data["settle_s"]),
            fingerprint=str(data["fingerprint"]),
            fields=fields,
        )


@functools.cache
def shipped_table() -> LaunchTable:
    """The shipped table, loaded once per process (the envs share it; it is never changed)."""
    return LaunchTable.load(LAUNCH_FILE)


def draw_row(table: LaunchTable, pitch_ref: float, rng: np.random.Generator) -> int:
    """A row of the flight whose trimmed pitch is nearest ``pitch_ref`` (rad), uniform over
    its rows, from ``rng`` (one integer draw)."""
    rows = table.rows_near(pitch_ref)
    return int(rows[rng.integers(rows.size)])


def flight_states(
    table: LaunchTable,
    picks: np.ndarray,
    u: np.ndarray,
    noise: InitialStateNoise,
    roll_ref: np.ndarray,
    params: AerobatParams,
) -> tuple[np.ndarray, np.ndarray]:
    """Start states from launch rows, perturbed.

    Row ``picks[j]`` is rotated to yaw 0 and spread by ``FLIGHT_NOISE_SCALE`` times ``noise``
    with the uniform draws ``u[j]`` in [-1, 1]: pitch by ``noise.pitch u[j, 0]``, roll to
    ``roll_ref[j]`` plus ``noise.roll u[j, 1]`` (u[j, 2], the rest start's yaw, is unused),
    body rates by ``noise.omega u[j, 3:6]`` (body), velocity by ``noise.velocity u[j, 6:9]``
    (world). Everything the body frame carries (wings, linkage, FDCs, feathering, inflow)
    stays as recorded; the state of a mechanism that is off in ``params`` is zeroed.

    Args:
        table: the launch table.
        picks: (M,) row indices.
        u: (M, 9) uniform draws in [-1, 1].
        noise: the task's initial-state spread.
        roll_ref: (M,) roll references, rad.
        params: the robot's parameters (which mechanisms are on).

    Returns:
        (M, STATE_SIZE) states and (M, 8) FDC references held, m.
    """
    s = table.states[picks].copy()
    view = it.STATE.named(s)
    k = FLIGHT_NOISE_SCALE
    R = view.R_world_body.reshape(-1, 3, 3)
    pitch, roll, yaw = pitch_of(R), roll_of(R), yaw_of(R)
    new_R = np.empty_like(R)
    for j in range(s.shape[0]):
        new_R[j] = rotation_from_euler(
            roll=roll[j] + roll_ref[j] + k * noise.roll * u[j, 1],
            pitch=pitch[j] + k * noise.pitch * u[j, 0],
        )
    view.R_world_body = new_R.reshape(-1, 9)
    c, sn = np.cos(-yaw), np.sin(-yaw)
    v = view.velocity
    vx, vy = c * v[:, 0] - sn * v[:, 1], sn * v[:, 0] + c * v[:, 1]
    view.velocity = np.column_stack([vx, vy, v[:, 2]]) + k * noise.velocity * u[:, 6:9]
    view.omega_body = view.omega_body + k * noise.omega * u[:, 3:6]
    view.position = 0.0
    if not params.feathering.enabled:
        view.feather_angles = 0.0
        view.feather_rates = 0.0
    if not params.inflow.enabled:
        for f in ("inflow_velocity", "inflow_mean_force", "inflow_sum", "inflow_time"):
            setattr(view, f, 0.0)
    return s, table.fdc_references[picks].copy()
