"""The Gymnasium adapter: Aerobat tasks as ``gymnasium.Env`` and ``gymnasium.vector.VectorEnv``.

Registered ids (``aerobat_gym/__init__.py``): ``Aerobat/PitchHold``, ``Aerobat/PitchTrack``,
``Aerobat/GustRejection``, ``Aerobat/AttitudeHold``, each as ``-v1`` (the paper's robot,
``AerobatParams.paper_2021()``) and ``-v2`` (the robot as built, the parameters' defaults).
This layer knows nothing of any
learning library (checked by tests/test_layering.py); the SB3 adapter lives in ``agents/``.
"""

from aerobat_gym.envs.base import (
    AerobatEnv,
    AttitudeHoldEnv,
    GustRejectionEnv,
    PitchHoldEnv,
    PitchTrackEnv,
)
from aerobat_gym.envs.config import (
    DomainRandomization,
    GustModel,
    ReferenceSteps,
    RewardWeights,
    SensorNoise,
    TaskConfig,
)
from aerobat_gym.envs.core import AerobatBatch
from aerobat_gym.envs.vector import (
    AerobatVectorEnv,
    AttitudeHoldVectorEnv,
    GustRejectionVectorEnv,
    PitchHoldVectorEnv,
    PitchTrackVectorEnv,
)

__all__ = [
    "AerobatBatch",
    "AerobatEnv",
    "AerobatVectorEnv",
    "AttitudeHoldEnv",
    "AttitudeHoldVectorEnv",
    "DomainRandomization",
    "GustModel",
    "GustRejectionEnv",
    "GustRejectionVectorEnv",
    "PitchHoldEnv",
    "PitchHoldVectorEnv",
    "PitchTrackEnv",
    "PitchTrackVectorEnv",
    "ReferenceSteps",
    "RewardWeights",
    "SensorNoise",
    "TaskConfig",
]
