"""simcore: the shared, numpy-only core of iamarl.

Every host of the paper's agents (the batched training envs, the highway-env lane change,
the SUMO lane change, the robot navigation course) steps agents through the kernels in
this package, so a car or a robot moves identically wherever it is hosted.

Modules:
    config       typed, frozen dataclass configs with validated dict overrides
    kinematics   batched unicycle and kinematic-bicycle kernels (exact zero-order-hold arcs)
    geometry     batched collision tests (circles, oriented boxes, rectangular bounds)
    rules        the paper's reward, termination and success rules
    observation  the shared observation layout (own state, goal, others) and its assembly
    scenario     the scenario description every domain fills in
    batched_env  the batched multi-agent env base (autoreset, preallocated arrays)
    adapters     PettingZoo ParallelEnv and Gymnasium single-agent views
    pictures     record an episode's frames, save GIFs and filmstrips (Pillow)

Nothing here imports torch, gymnasium or pettingzoo at module import time except
``adapters``, which is imported lazily by the domain packages; ``pictures`` needs Pillow
and is imported only by whoever draws.
"""

from simcore.config import ConfigError, from_dict
from simcore.observation import ObservationLayout

__all__ = ["ConfigError", "ObservationLayout", "from_dict"]
