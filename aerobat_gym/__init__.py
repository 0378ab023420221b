"""aerobat_gym: a simulator of Northeastern's Aerobat bat robot (Sihite et al., SPIE 2021).

Layers (each imports only those above it): ``params`` -> ``physics`` -> ``control`` -> ``envs``.

Importing the package registers the Gymnasium ids below (entry points are strings, so nothing
heavy loads until an env is made); ``gym.make("aerobat_gym:Aerobat/PitchHold-v1")`` imports it
first, which makes the ids available in fresh processes (e.g. SubprocVecEnv workers).
"""

import os

# numba's parallel kernels run on GNU OpenMP, whose waiting threads by default spin for
# milliseconds after every parallel call. On a loaded machine, or with torch's OpenMP threads
# beside them (PPO), spinning threads take the cores from working ones: the 2-thread vector env
# ran 3x slower than one thread and a PPO update 15x slower (docs/benchmarks.md). Passive
# waiting costs little on an idle machine. OpenMP reads this when it loads (numba's first
# parallel call, or importing torch), so it is set first thing; a value set by the user wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: Registered ids: (class name stem, max_episode_steps at the default 50 Hz, model). The model
#: is a key of ``aerobat_gym.params.MODELS``, passed to the env as its ``model`` argument: v1
#: runs the paper's robot (``AerobatParams.paper_2021()``), v2 the robot as built (the
#: parameters' defaults, ``AerobatParams.as_built()``); ``params=`` overrides either. A v2 id
#: also passes ``version="v2"``: its task is the v2 preset (``aerobat_gym.envs.tasks.PRESETS``:
#: starting in flight, the pitch tasks in the plane of symmetry, v2 reference and gust ranges).
ENV_IDS: dict[str, tuple[str, int, str]] = {
    "Aerobat/PitchHold-v1": ("PitchHold", 250, "paper_2021"),  # 5 s
    "Aerobat/PitchTrack-v1": ("PitchTrack", 500, "paper_2021"),  # 10 s
    "Aerobat/GustRejection-v1": ("GustRejection", 500, "paper_2021"),  # 10 s
    "Aerobat/AttitudeHold-v1": ("AttitudeHold", 250, "paper_2021"),  # 5 s
    "Aerobat/PitchHold-v2": ("PitchHold", 250, "as_built"),
    "Aerobat/PitchTrack-v2": ("PitchTrack", 500, "as_built"),
    "Aerobat/GustRejection-v2": ("GustRejection", 500, "as_built"),
    "Aerobat/AttitudeHold-v2": ("AttitudeHold", 250, "as_built"),
}

for _id, (_stem, _steps, _model) in ENV_IDS.items():
    if _id not in registry:
        _version = _id.rsplit("-", 1)[1]
        register(
            id=_id,
            entry_point=f"aerobat_gym.envs:{_stem}Env",
            vector_entry_point=f"aerobat_gym.envs:{_stem}VectorEnv",
            max_episode_steps=_steps,
            kwargs={"model": _model, **({"version": _version} if _version != "v1" else {})},
        )
