"""The paper's multi-objective MuJoCo locomotion tasks (§5.1 and Appendix A.2), taught in Chapter 6.

Mo-HalfCheetah and Mo-Hopper are MO-Gymnasium's ``mo-halfcheetah-v5`` and ``mo-hopper-v5``, as
the paper says. Mo-Walker, Mo-Ant and Mo-Humanoid are built here on gymnasium's v5 classes and
registered as ``moirl_lite/MoWalker-v0``, ``moirl_lite/MoAnt-v0`` and ``moirl_lite/MoHumanoid-v0``
(1 000-step limit). Every vector reward follows one convention, MO-Gymnasium's:

* **velocity** objectives are the body's displacement over the control step divided by ``dt``
  (gymnasium's ``x_velocity``/``y_velocity``), unweighted;
* the **control cost** objective is ``−‖a‖²``, i.e. gymnasium's control cost with its weight
  removed (MO-Gymnasium reverts the weight the same way), so it is ≤ 0;
* the **healthy reward** (+1 while healthy, 0 on the step that falls) is added to *every*
  dimension, as Appendix A.2 states for Walker, Ant, Hopper and Humanoid; HalfCheetah has none.

Choices where Appendix A.2 is silent or does not match v5 (tested in ``tests/test_mujoco_envs.py``):

* **Mo-Walker** = ``[v_x, −‖a‖²] + healthy``. This is exactly MO-Gymnasium's ``mo-walker2d-v5``
  (the test checks it step by step); 17-D observation, 6-D action, as the paper says.
* **Mo-Ant** = ``[v_x, −‖a‖²] + healthy``. Gymnasium's contact cost is left out, because the paper
  names only the two objectives; contact forces are also left out of the observation
  (``include_cfrc_ext_in_observation=False``), which gives the paper's 27-D observation.
  MO-Gymnasium's ``mo-ant-v5`` is a different, 3-objective task (it adds ``v_y``).
* **Mo-Humanoid** = ``[v_x, v_y, θ_left elbow, θ_right elbow, −‖a‖²] + healthy``, with the elbow
  angles the hinge positions in radians (range −90° … 50°; higher means a straighter arm). The
  healthy reward is +1 as the paper says, not gymnasium's 5. The paper's 378-D observation is
  gymnasium v4's 376 plus the x, y position; we keep v5's default 348-D observation, which
  excludes the position like every other task here.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.mujoco.ant_v5 import AntEnv
from gymnasium.envs.mujoco.humanoid_v5 import HumanoidEnv
from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv
from gymnasium.spaces import Box

MO_WALKER, MO_ANT, MO_HUMANOID = "moirl_lite/MoWalker-v0", "moirl_lite/MoAnt-v0", "moirl_lite/MoHumanoid-v0"
TIME_LIMIT = 1_000

# name -> (gymnasium id, objectives, the paper's training preferences of §5.1)
LOCOMOTION = {
    "halfcheetah": ("mo-halfcheetah-v5", ("x-velocity", "control"), [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]),
    "walker": (MO_WALKER, ("x-velocity", "control"), [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]),
    "ant": (MO_ANT, ("x-velocity", "control"), [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]),
    "hopper": ("mo-hopper-v5", ("x-velocity", "height", "control"),
               [[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]]),
    "humanoid": (MO_HUMANOID, ("x-velocity", "y-velocity", "left elbow", "right elbow", "control"),
                 [[0.6 if i == j else 0.1 for j in range(5)] for i in range(5)]),
}


def control_objective(action) -> float:
    """−‖a‖²: the control cost objective shared by every locomotion task (no weight)."""
    return -float(np.sum(np.square(action)))


class _SpeedAndEffort:
    """``[v_x, −‖a‖²] + healthy``: the two objectives of Mo-Walker and Mo-Ant, on top of a gymnasium robot."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.reward_space = Box(low=-np.inf, high=np.inf, shape=(2,))
        self.reward_dim = 2

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        vector = np.array([info["x_velocity"], control_objective(action)]) + info["reward_survive"]
        return obs, vector.astype(np.float32), terminated, truncated, info


class MoWalker(_SpeedAndEffort, Walker2dEnv):
    """Mo-Walker: ``[v_x, −‖a‖²] + healthy`` on gymnasium's Walker2d-v5 (Appendix A.2)."""


class MoAnt(_SpeedAndEffort, AntEnv):
    """Mo-Ant: ``[v_x, −‖a‖²] + healthy`` on gymnasium's Ant-v5, 27-D observation (Appendix A.2)."""

    def __init__(self, include_cfrc_ext_in_observation: bool = False, **kwargs):
        super().__init__(include_cfrc_ext_in_observation=include_cfrc_ext_in_observation, **kwargs)


class MoHumanoid(HumanoidEnv):
    """Mo-Humanoid: ``[v_x, v_y, θ_left elbow, θ_right elbow, −‖a‖²] + healthy`` (Appendix A.2)."""

    def __init__(self, healthy_reward: float = 1.0, **kwargs):
        super().__init__(healthy_reward=healthy_reward, **kwargs)
        self.reward_space = Box(low=-np.inf, high=np.inf, shape=(5,))
        self.reward_dim = 5

    def elbow_angles(self) -> tuple[float, float]:
        """(left, right) elbow hinge angles in radians."""
        return float(self.data.joint("left_elbow").qpos[0]), float(self.data.joint("right_elbow").qpos[0])

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        left, right = self.elbow_angles()
        vector = np.array([info["x_velocity"], info["y_velocity"], left, right, control_objective(action)])
        return obs, (vector + info["reward_survive"]).astype(np.float32), terminated, truncated, info


def _mujoco_warning(message: str) -> None:
    """MuJoCo's warnings as Python warnings, minus one that gymnasium's own HalfCheetah model triggers."""
    if "settotalmass" in message:  # MuJoCo 4 deprecates an attribute of gymnasium's half_cheetah.xml; harmless
        return
    warnings.warn(f"MuJoCo: {message.strip()}", RuntimeWarning, stacklevel=2)


# Once, on import: MuJoCo's warnings go through Python's ``warnings``, not raw stderr (which notebooks show).
mujoco.set_mju_user_warning(_mujoco_warning)


def register_envs() -> None:
    """Register Mo-Walker, Mo-Ant and Mo-Humanoid with gymnasium (idempotent)."""
    for env_id, cls in ((MO_WALKER, MoWalker), (MO_ANT, MoAnt), (MO_HUMANOID, MoHumanoid)):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=cls, max_episode_steps=TIME_LIMIT)
