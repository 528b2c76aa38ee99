"""EnvPool's batched environments (``envpool.make(..., env_type="gymnasium")``) as the
``gymnasium.vector`` environment the learners step.

EnvPool steps all its environments in one call into C++, and resets an environment on the
step *after* the one that ends its episode (that step ignores the action, returns the first
observation and a reward of 0). The learners need the reset within the ending step
(``AutoresetMode.SAME_STEP``), so that they bootstrap a truncated episode from its final
observation and never train on the reset step. ``EnvPoolVecEnv`` gives them that: after a step
that ends episodes it steps the ended environments once more, alone, puts their first
observations in place of the final ones, and returns the final ones in
``info["final_obs"]``, as Gymnasium's own vector environments do.

EnvPool seeds its environments when it is made (``envpool.make(..., seed=S)``) and cannot be
reseeded on reset, so the seeds a ``learn`` passes to ``reset`` are not used: a run is
reproducible from the pool's seed and the agent's. Give the pool itself to an agent
(``a2c.PPO(envpool.make("HalfCheetah-v5", env_type="gymnasium", num_envs=8), ...)``); it is
wrapped here.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

__all__ = ["EnvPoolVecEnv", "is_envpool"]


def is_envpool(env: Any) -> bool:
    """Whether ``env`` is an EnvPool pool (of any API)."""
    return any(cls.__module__.split(".")[0] == "envpool" for cls in type(env).__mro__)


class EnvPoolVecEnv(VectorEnv):
    """An EnvPool pool made with ``env_type="gymnasium"``, resetting as ``SAME_STEP``.

    :param pool: the pool (``envpool.make(task_id, env_type="gymnasium", num_envs=N, ...)``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, pool: Any):
        if "Gymnasium" not in type(pool).__name__:
            raise ValueError(
                f"the EnvPool pool {type(pool).__name__} has the old Gym API; make it with "
                'envpool.make(..., env_type="gymnasium")'
            )
        self.pool = pool
        self.num_envs = int(pool.config["num_envs"])
        self.single_observation_space = pool.observation_space
        self.single_action_space = pool.action_space
        self.observation_space = batch_space(pool.observation_space, self.num_envs)
        self.action_space = batch_space(pool.action_space, self.num_envs)
        self.spec = getattr(pool, "spec", None)
        self._idle_action = np.zeros(pool.action_space.shape, dtype=pool.action_space.dtype)

    @property
    def env_id(self) -> str:
        """The pool's task id, such as ``HalfCheetah-v5``."""
        return str(self.pool.config.get("task_id", type(self.pool).__name__))

    def reset(self, *, seed: Optional[Any] = None, options: Optional[dict] = None) -> "tuple[np.ndarray, dict]":
        """Resets every environment; ``seed`` is not used (see the module's documentation)."""
        observations, _ = self.pool.reset()
        return np.asarray(observations), {}

    def step(self, actions: Any) -> "tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]":
        observations, rewards, terminated, truncated, _ = self.pool.step(np.asarray(actions))
        observations = np.array(observations)
        terminated, truncated = np.asarray(terminated, dtype=bool), np.asarray(truncated, dtype=bool)
        info: "dict[str, Any]" = {}
        ended = np.flatnonzero(terminated | truncated)
        if len(ended):
            final = np.empty(self.num_envs, dtype=object)
            for i in ended:
                final[i] = observations[i].copy()
            idle = np.repeat(self._idle_action[None], len(ended), axis=0)
            first, _, _, _, reset_info = self.pool.step(idle, ended.astype(np.int32))
            for row, i in zip(np.asarray(first), np.asarray(reset_info["env_id"])):
                observations[i] = row
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[ended] = True
            info = {"final_obs": final, "_final_obs": mask}
        return observations, np.asarray(rewards, dtype=np.float64), terminated, truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        close = getattr(self.pool, "close", None)
        if close is not None:
            close()
