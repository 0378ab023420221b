"""The paper's pitch controller (eq. 8) as a policy with Stable-Baselines3's ``predict`` signature.

It reads only the observation (its ``pitch_error`` entry, and ``roll_error`` in AttitudeHold),
so it is evaluated exactly like a trained model:

    l_ref = l_ref,zp + K_c (theta_ref - theta)          (eq. 8, shipped l_ref,zp and K_c)
    a     = (l_ref - mid) / half_range                  (the env's affine action map, clipped)

AttitudeHold (per-wing actions, beyond the paper) adds a roll term of ours on the per-wing
difference of one FDC, chosen per model (:data:`ROLL_TERMS`):

    l_left[k]  = l_ref[k] + K_roll (phi_ref - phi)      phi = bank = asin(R[2, 1]), > 0 with the
    l_right[k] = l_ref[k] - K_roll (phi_ref - phi)      left wing (body +y) up

**v1 (paper_2021): L5a, K_roll = +3 mm/rad.** L5a has the largest lift authority in hover
(docs/sensitivity.md: d(lift)/d(L5a) = -36 mN/mm), so the direct effect calls for K_roll < 0;
in the v1 backward, sinking limit cycle every negative gain tried fails and positive gains
hold, so something other than the direct lift difference dominates there. Chosen on
AttitudeHold-v1 seeds 500-523 (not the held-out 1000-1049) from 0, +-2, +-5, -10 and +1, +3, +8
mm/rad: every negative gain fails every episode, +3 mm/rad keeps all 24 with the best mean
return (-1487; +2: -1515, +5: -1616, 0: 4 of 12 survive).

**v2 (as_built): L3b, K_roll = -20 mm/rad.** On the as-built robot an L5a term holds at most
7 of 8 episodes (seeds 500-507) at any gain tried (-5 to +80 mm/rad). Of L3b, L3c, L5a and L5b
at +-10 and +-30 mm/rad, only L3b with a negative gain holds 8 of 8. On seeds 500-523: -3
mm/rad keeps none, -5 keeps 23 of 24 (mean return -2133), -10, -20 and -30 keep all 24 (-68.3,
-60.7, -60.8): -20, the best, inside the range that holds. Uncontrolled, the lateral mode it
stabilizes grows about 60-fold a second (docs/as_built_flight.md).
"""

from __future__ import annotations

import numpy as np

from aerobat_gym.control.pitch import PitchController, shipped_pitch_controller

#: The AttitudeHold roll term of each model [ours]: (FDC index in L3b, L3c, L5a, L5b; gain,
#: m/rad), see the module docstring. Parameters of no named model get the default model's.
ROLL_TERMS: dict[str, tuple[int, float]] = {
    "paper_2021": (2, 3e-3),  # L5a: a 10 deg roll error moves each wing's L5a by 0.52 mm
    "as_built": (0, -2e-2),  # L3b: 10 deg moves each wing's L3b by 3.5 mm
}
#: v1's roll gain, m/rad on L5a.
K_ROLL_L5A = ROLL_TERMS["paper_2021"][1]
_DEFAULT_ROLL_MODEL = "as_built"


class BaselinePolicy:
    """Eq. (8) for an Aerobat env, acting from observations alone.

    Args:
        obs_names: the env's observation names (``env.unwrapped.obs_names``).
        fdc_min: (4,) the lower corner of the env's action box, m (``env.unwrapped.sim``).
        fdc_max: (4,) its upper corner, m.
        controller: eq. (8) values (default: the shipped ones of the default robot,
            ``AerobatParams().pitch_control``; :meth:`for_env` takes the env's).
        k_roll: roll gain for per-wing envs, m/rad (default: the default model's,
            :data:`ROLL_TERMS`; :meth:`for_env` takes the env's model's).
        roll_fdc: index (in L3b, L3c, L5a, L5b) of the FDC the roll term moves.
    """

    def __init__(
        self,
        obs_names,
        fdc_min,
        fdc_max,
        controller: PitchController | None = None,
        k_roll: float | None = None,
        roll_fdc: int | None = None,
    ) -> None:
        names = list(obs_names)
        if "pitch_error" not in names:
            raise ValueError("the observation has no 'pitch_error' entry: not an Aerobat env")
        self.i_pitch_error = names.index("pitch_error")
        self.i_roll_error = names.index("roll_error") if "roll_error" in names else None
        self.per_wing = any(n.endswith("_right") for n in names)
        self.controller = controller or shipped_pitch_controller()
        self.fdc_min = np.asarray(fdc_min, dtype=float)
        self.fdc_max = np.asarray(fdc_max, dtype=float)
        default_fdc, default_gain = ROLL_TERMS[_DEFAULT_ROLL_MODEL]
        self.k_roll = float(default_gain if k_roll is None else k_roll)
        self.roll_fdc = default_fdc if roll_fdc is None else roll_fdc
        if not (isinstance(self.roll_fdc, int) and 0 <= self.roll_fdc < 4):
            raise ValueError(
                f"roll_fdc = {roll_fdc!r} is invalid; valid: an FDC index 0-3 (L3b, L3c, L5a, L5b)"
            )
        self.obs_dim = len(names)

    @classmethod
    def for_env(cls, env, **kwargs) -> BaselinePolicy:
        """The baseline for a (possibly wrapped) Aerobat env, with the shipped values of the
        env's robot (``params.pitch_control``: v1's on a v1 task, the as-built calibration's on
        v2) unless ``controller`` is given, and the roll term of the env's model
        (:data:`ROLL_TERMS`) unless ``k_roll`` or ``roll_fdc`` is given."""
        base = env.unwrapped
        kwargs.setdefault("controller", shipped_pitch_controller(base.sim.params))
        fdc, gain = ROLL_TERMS.get(getattr(base, "model", ""), ROLL_TERMS[_DEFAULT_ROLL_MODEL])
        kwargs.setdefault("k_roll", gain)
        kwargs.setdefault("roll_fdc", fdc)
        return cls(base.obs_names, base.sim.fdc_min, base.sim.fdc_max, **kwargs)

    def _to_action(self, l_ref: np.ndarray) -> np.ndarray:
        mid = 0.5 * (self.fdc_max + self.fdc_min)
        half = 0.5 * (self.fdc_max - self.fdc_min)
        return np.clip((l_ref - mid) / half, -1.0, 1.0)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Actions for observation(s) (obs_dim,) or (N, obs_dim); returns (actions, state).

        ``state``, ``episode_start`` and ``deterministic`` are accepted for SB3 compatibility;
        the controller is static and deterministic.
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = np.atleast_2d(obs)
        if obs.shape[1] != self.obs_dim:
            raise ValueError(f"observation has {obs.shape[1]} entries, expected {self.obs_dim}")
        pitch_error = obs[:, self.i_pitch_error]
        # eq. (8) with the reference folded in: theta_ref - theta is the observed error
        pitch_ref = self.controller.pitch_ref
        l_ref = self.controller(pitch_ref - pitch_error, pitch_ref=pitch_ref)
        if self.per_wing:
            left = l_ref.copy()
            right = l_ref.copy()
            if self.i_roll_error is not None:
                d = self.k_roll * obs[:, self.i_roll_error]
                left[:, self.roll_fdc] += d
                right[:, self.roll_fdc] -= d
            left = np.clip(left, self.fdc_min, self.fdc_max)
            right = np.clip(right, self.fdc_min, self.fdc_max)
            act = np.concatenate([self._to_action(left), self._to_action(right)], axis=1)
        else:
            act = self._to_action(l_ref)
        act = act.astype(np.float32)
        return (act[0] if single else act), state
