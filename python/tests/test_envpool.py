"""EnvPool's pools through the bridge: its next-step resets turned into the same-step resets
the learners need. A stand-in pool with EnvPool's reset rule (no EnvPool needed) must train
exactly as Gymnasium's own vector environment of the same environment; with EnvPool
installed, a real pool trains too."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from a2c import PPO
from a2c.common.envpool import EnvPoolVecEnv, is_envpool

SETTINGS = dict(n_steps=16, batch_size=16, n_epochs=2, seed=1, progress_bar=False)


class Walk(gym.Env):
    """A deterministic walk: the position moves by the action; an episode of environment
    `i` ends by termination past +-1.5, or by truncation after `4 + i` steps."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (2,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, index=0):
        self.index, self.position, self.steps = index, 0.0, 0

    def observe(self):
        return np.array([self.position, self.steps / 10.0])

    def reset(self, *, seed=None, options=None):
        self.position, self.steps = 0.1 * self.index, 0
        return self.observe(), {}

    def step(self, action):
        self.position += float(action[0])
        self.steps += 1
        reward = -abs(self.position - 1.0)
        terminated = abs(self.position) > 1.5
        truncated = not terminated and self.steps >= 4 + self.index
        return self.observe(), reward, terminated, truncated, {}


class NextStepPool:
    """Walks with EnvPool's API and reset rule: the step after an episode ends resets that
    environment, ignores its action, and returns its first observation with a reward of 0."""

    __module__ = "envpool.standin"

    def __init__(self, num_envs):
        self.envs = [Walk(i) for i in range(num_envs)]
        self.ended = np.zeros(num_envs, dtype=bool)
        self.config = {"num_envs": num_envs, "task_id": "Walk-v0"}
        self.observation_space, self.action_space = Walk.observation_space, Walk.action_space

    def reset(self):
        self.ended[:] = False
        return np.stack([e.reset()[0] for e in self.envs]), {"env_id": np.arange(len(self.envs))}

    def step(self, actions, env_id=None):
        ids = np.arange(len(self.envs)) if env_id is None else np.asarray(env_id)
        rows = []
        for action, i in zip(actions, ids):
            if self.ended[i]:
                self.ended[i] = False
                rows.append((self.envs[i].reset()[0], 0.0, False, False))
            else:
                observation, reward, terminated, truncated, _ = self.envs[i].step(action)
                self.ended[i] = terminated or truncated
                rows.append((observation, reward, terminated, truncated))
        columns = list(zip(*rows))
        return (np.stack(columns[0]), np.array(columns[1]), np.array(columns[2]), np.array(columns[3]),
                {"env_id": ids.astype(np.int32)})


NextStepPool.__name__ = "WalkGymnasiumEnvPool"


def weights(model):
    return {k: v.copy() for k, v in model.get_parameters()["policy"].items()}


def test_a_pool_with_next_step_resets_trains_as_gymnasiums_same_step_vector_env():
    pool = NextStepPool(3)
    assert is_envpool(pool)
    via_pool = PPO("MlpPolicy", pool, **SETTINGS)
    via_pool.learn(240)
    gymnasium_envs = SyncVectorEnv([lambda i=i: Walk(i) for i in range(3)], autoreset_mode=AutoresetMode.SAME_STEP)
    via_gymnasium = PPO("MlpPolicy", gymnasium_envs, **SETTINGS)
    via_gymnasium.learn(240)
    assert via_pool.env_id == "Walk-v0"
    # Both saw the same episodes: same returns, and the same weights to the bit.
    assert via_pool.episode_returns == via_gymnasium.episode_returns
    assert len(via_pool.episode_returns) > 20
    got, expected = weights(via_pool), weights(via_gymnasium)
    assert got.keys() == expected.keys() and all(np.array_equal(got[k], expected[k]) for k in got)


def test_the_adapter_returns_final_observations_and_first_ones_in_the_ending_step():
    envs = EnvPoolVecEnv(NextStepPool(2))
    envs.reset()
    for _ in range(3):
        observations, rewards, terminated, truncated, info = envs.step(np.zeros((2, 1), np.float32))
    assert not terminated.any() and not truncated.any() and info == {}
    # Environment 0 is truncated at its 4th step: the final observation is in info, the first
    # observation of the next episode in its row; environment 1 goes on.
    observations, rewards, terminated, truncated, info = envs.step(np.zeros((2, 1), np.float32))
    assert list(truncated) == [True, False] and list(info["_final_obs"]) == [True, False]
    assert np.array_equal(info["final_obs"][0], [0.0, 0.4])
    assert np.array_equal(observations[0], [0.0, 0.0]) and np.array_equal(observations[1], [0.1, 0.4])
    assert rewards[0] == -1.0


def test_a_pool_of_the_old_gym_api_is_refused():
    old = type("WalkGymEnvPool", (NextStepPool,), {"__module__": "envpool.standin"})(2)
    with pytest.raises(ValueError, match='env_type="gymnasium"'):
        PPO("MlpPolicy", old, **SETTINGS)


def test_a_real_envpool_pool_trains():
    envpool = pytest.importorskip("envpool")
    pool = envpool.make("Pendulum-v1", env_type="gymnasium", num_envs=2, seed=0)
    model = PPO("MlpPolicy", pool, **SETTINGS)
    model.learn(416)  # 13 rollouts of 2 x 16 steps: one 200-step episode of each environment
    assert model.num_timesteps == 416 and len(model.episode_returns) == 2
