"""The paper's pitch controller (eq. 8) as a policy with Stable-Baselines3's ``predict`` signature.

It reads only the observation (its ``pitch_error`` entry, and ``roll_error`` in AttitudeHold),
so it is evaluated exactly like a trained model:

    l_ref = l_ref,zp + K_c (theta_ref - theta)          (eq. 8, shipped l_ref,zp and K_c)
    a     = (l_ref - mid) / half_range                  (the env's affine action map, clipped)

AttitudeHold (per-wing actions, beyond the paper) adds the natural analytical extension, a roll
term on the per-wing difference of L5a, the FDC with the largest lift authority
(docs/sensitivity.md: d(lift)/d(L5a) = -36 mN/mm, the humerus untouched):

    L5a_left  = L5a + K_roll (phi_ref - phi)            phi = bank = asin(R[2, 1]), > 0 with the
    L5a_right = L5a - K_roll (phi_ref - phi)            left wing (body +y) up

In hover a shorter rocker arm lifts its wing more (docs/flight_physics.md), so the direct effect
calls for K_roll < 0. On the v1 model, in its backward, sinking limit cycle, every negative
gain tried fails and positive gains hold (``K_ROLL_L5A``): something other than the direct
lift difference dominates the roll response there. We have not analysed it (the lateral Floquet
mode is unstable, docs/reproduction.md); the gain is an empirical choice.
"""

from __future__ import annotations

import numpy as np

from aerobat_gym.control.pitch import PitchController, shipped_pitch_controller

#: Roll gain of the AttitudeHold extension, m/rad on L5a [ours]: a 10 deg roll error moves each
#: wing's L5a by 0.52 mm, 7 % of its range. Chosen on AttitudeHold-v1 seeds 500-523 (not the
#: held-out 1000-1049) from 0, +-2, +-5, -10 and +1, +3, +8 mm/rad: every negative gain (the first
#: round's was -5 mm/rad) fails every episode, +3 mm/rad keeps all 24
#: with the best mean return (-1487; +2: -1515, +5: -1616, 0: 4 of 12 survive).
K_ROLL_L5A = 3e-3
_L5A = 2


class BaselinePolicy:
    """Eq. (8) for an Aerobat env, acting from observations alone.

    Args:
        obs_names: the env's observation names (``env.unwrapped.obs_names``).
        fdc_min: (4,) the lower corner of the env's action box, m (``env.unwrapped.sim``).
        fdc_max: (4,) its upper corner, m.
        controller: eq. (8) values (default: the shipped ones of the default robot,
            ``AerobatParams().pitch_control``; :meth:`for_env` takes the env's).
        k_roll: roll gain on L5a for per-wing envs, m/rad.
    """

    def __init__(
        self,
        obs_names,
        fdc_min,
        fdc_max,
        controller: PitchController | None = None,
        k_roll: float = K_ROLL_L5A,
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
        self.k_roll = float(k_roll)
        self.obs_dim = len(names)

    @classmethod
    def for_env(cls, env, **kwargs) -> BaselinePolicy:
        """The baseline for a (possibly wrapped) Aerobat env, with the shipped values of the
        env's robot (``params.pitch_control``: v1's on a v1 task, the as-built calibration's on
        v2) unless ``controller`` is given."""
        base = env.unwrapped
        kwargs.setdefault("controller", shipped_pitch_controller(base.sim.params))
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
                left[:, _L5A] += d
                right[:, _L5A] -= d
            left = np.clip(left, self.fdc_min, self.fdc_max)
            right = np.clip(right, self.fdc_min, self.fdc_max)
            act = np.concatenate([self._to_action(left), self._to_action(right)], axis=1)
        else:
            act = self._to_action(l_ref)
        act = act.astype(np.float32)
        return (act[0] if single else act), state
