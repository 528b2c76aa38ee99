"""The Python package: its interface, determinism, the Gymnasium bridge, bad input, and run
folders shared with the command line. Run with `pytest python/tests` after
`pip install ./python`."""

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import a2c

REPO = Path(__file__).resolve().parents[2]
# Small runs: a rollout of 2 x 64 steps, one minibatch of 64.
SMALL = dict(n_envs=2, n_steps=64, minibatch_size=64, ppo_epochs=2, progress_bar=False)


class Recorder(gym.Env):
    """Rewards 1 per step, truncates after `limit` steps, records the actions it is given;
    its observation is (step count, episode count); `bad_at` makes step `bad_at` return NaN
    and `raise_at` makes it raise."""

    def __init__(self, limit=5, bad_at=None, raise_at=None):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.action_space = gym.spaces.Box(np.array([0.0, -10.0]), np.array([1.0, 10.0]), dtype=np.float64)
        self.limit, self.bad_at, self.raise_at = limit, bad_at, raise_at
        self.actions, self.t, self.episodes, self.total = [], 0, 0, 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.episodes = 0, self.episodes + 1
        return np.array([0.0, float(self.np_random.integers(1000))]), {}

    def step(self, action):
        self.actions.append(np.array(action))
        self.t += 1
        self.total += 1
        if self.total == self.raise_at:
            raise RuntimeError("the environment broke")
        observation = np.array([float(self.t), 0.0])
        if self.total == self.bad_at:
            observation[0] = np.nan
        return observation, 1.0, False, self.t >= self.limit, {}


def test_learn_predict_and_evaluate_on_a_gymnasium_id():
    model = a2c.PPO("Pendulum-v1", seed=0, **SMALL)
    assert model.learn(256) is model
    assert model.num_timesteps == 256
    action, state = model.predict(np.zeros(3), deterministic=True)
    assert state is None and action.shape == (1,) and -2.0 <= action[0] <= 2.0
    batch, _ = model.predict(np.zeros((4, 3)), deterministic=False)
    assert batch.shape == (4, 1) and np.all(np.abs(batch) <= 2.0)
    result = a2c.evaluate(model, "Pendulum-v1", n_episodes=3)
    assert len(result.returns) == 3 and result.stderr > 0
    assert result.mean == pytest.approx(np.mean(result.returns))


def test_the_same_seed_gives_the_same_learning_curve_and_sync_equals_async():
    def curve(seed, vectorization="sync"):
        model = a2c.A2C("Pendulum-v1", seed=seed, vectorization=vectorization, **SMALL)
        model.learn(1024)
        return model.episode_returns, model.predict(np.ones(3), deterministic=True)[0]

    first, again, other = curve(3), curve(3), curve(4)
    assert len(first[0]) == 4  # 2 environments x 512 steps / 200 per episode
    assert first[0] == again[0] and np.array_equal(first[1], again[1])
    assert first[0] != other[0]
    subprocesses = curve(3, "async")
    assert subprocesses[0] == first[0] and np.array_equal(subprocesses[1], first[1])


def test_the_bridge_maps_actions_to_the_bounds_and_keeps_truncation_and_final_observations():
    envs = [Recorder(limit=2), Recorder(limit=3)]
    vector = SyncVectorEnv([lambda e=e: e for e in envs], autoreset_mode=AutoresetMode.SAME_STEP)
    bridge = a2c._native.Bridge(vector)
    first = bridge.reset(seed=5)
    assert first == a2c._native.Bridge(vector).reset(seed=5)  # the same seeds again
    episodes = [e.episodes for e in envs]
    observations, rewards, terminated, truncated, finals = bridge.step([-1.0, 1.0, 1.0, 0.0])
    assert [list(a) for a in (envs[0].actions[0], envs[1].actions[0])] == [[0.0, 10.0], [1.0, 0.0]]
    assert rewards == [1.0, 1.0] and truncated == [False, False] and finals == [None, None]
    observations, _, terminated, truncated, finals = bridge.step([0.0, -1.0, 5.0, -5.0])
    assert list(envs[0].actions[1]) == [0.5, -10.0]
    assert list(envs[1].actions[1]) == [1.0, -10.0]  # clipped into [-1, 1] first
    assert truncated == [True, False] and terminated == [False, False]
    assert finals[0] == [2.0, 0.0] and finals[1] is None  # the true final observation
    assert observations[0] == 0.0  # environment 0 is in its next episode
    assert [e.episodes for e in envs] == [episodes[0] + 1, episodes[1]]


def test_unsupported_spaces_are_refused_naming_the_space():
    with pytest.raises(TypeError, match=r"unsupported action space Discrete\(2\)"):
        a2c.PPO("CartPole-v1")
    dict_env = gym.make("Pendulum-v1")
    dict_env.observation_space = gym.spaces.Dict({"x": gym.spaces.Box(-1, 1, (1,))})
    with pytest.raises(TypeError, match="unsupported observation space Dict"):
        a2c.A2C(dict_env)


def test_bad_settings_are_refused_with_the_config_s_messages():
    with pytest.raises(ValueError, match="gamma"):
        a2c.PPO("Pendulum-v1", gamma=2.0)
    with pytest.raises(ValueError, match=r"unexpected keyword argument 'gama'; did you mean gamma\?$"):
        a2c.PPO("Pendulum-v1", gama=0.9)
    with pytest.raises(TypeError, match="did you mean gamma"):
        a2c.A2C("MlpPolicy", "Pendulum-v1", gama=0.9)
    with pytest.raises(ValueError, match="n_envs=1"):
        a2c.PPO(Recorder(), n_envs=4)


def test_settings_reach_the_config_as_values_of_python_and_numpy_types():
    model = a2c.A2C("pendulum", gamma=np.float64(0.95), n_steps=np.int64(8), normalize_advantage=True,
                    hidden_layers=(16, 16), log_density="exact", progress_bar=False)
    lines = model.config.splitlines()
    for line in ['game = "control"', "gamma = 0.95", "n_steps = 8", "normalize_advantage = true",
                 "hidden_layers = [16, 16]", 'log_density = "exact"']:
        assert line in lines, (line, lines)
    assert not any(line.startswith("data_from") for line in lines)
    with pytest.raises(TypeError, match="a setting must be a bool, number, string or list, not dict"):
        a2c.A2C("pendulum", hidden_layers={"a": 1}, progress_bar=False)
    with pytest.raises(TypeError, match="unexpected keyword argument 'cost_bps'"):
        a2c.A2C("pendulum", cost_bps=10.0)


@pytest.mark.parametrize(
    "env, error, message",
    [
        (lambda: Recorder(limit=10, bad_at=150), ValueError, "non-finite (final )?observation"),
        (lambda: Recorder(limit=10, raise_at=150), RuntimeError, "the environment broke"),
    ],
)
def test_a_failing_environment_raises_and_leaves_the_agent_and_its_folder_as_they_were(tmp_path, env, error, message):
    model = a2c.A2C(env, seed=1, **SMALL)
    model.learn(128)
    model.save(tmp_path / "run")
    before = {p.name: p.read_bytes() for p in (tmp_path / "run").iterdir()}
    action = model.predict(np.ones(2), deterministic=True)[0]
    with pytest.raises(error, match=message):
        model.learn(1024)
    assert model.num_timesteps == 128
    assert np.array_equal(model.predict(np.ones(2), deterministic=True)[0], action)
    assert {p.name: p.read_bytes() for p in (tmp_path / "run").iterdir()} == before


def cli():
    """The command line built by `cargo build` or `cargo test` (in CARGO_TARGET_DIR where
    that is set)."""
    target = Path(os.environ.get("CARGO_TARGET_DIR") or REPO / "target")
    for profile in ("release", "debug"):
        binary = target / profile / "a2c"
        if binary.exists():
            return str(binary)
    pytest.fail("build the command line first (cargo build)")


def test_save_and_load_round_trip_through_the_command_line_s_run_folder(tmp_path):
    model = a2c.PPO("pendulum", seed=2, eval_every_steps=0, **SMALL)
    model.learn(512)
    folder = tmp_path / "run"
    model.save(folder)
    assert {"config.toml", "checkpoint.json", "checkpoint.safetensors", "scores.csv", "learning_curve.png"} <= {
        p.name for p in folder.iterdir()
    }
    loaded = a2c.load(folder)
    assert isinstance(loaded, a2c.PPO) and loaded.env_id == "pendulum"
    observations = np.random.default_rng(0).normal(size=(5, 3))
    assert np.array_equal(loaded.predict(observations, deterministic=True)[0], model.predict(observations, deterministic=True)[0])
    ours = a2c.evaluate(loaded, n_episodes=4, seed=11)
    shell = subprocess.run([cli(), "eval", str(folder), "--episodes", "4", "--seed", "11"], capture_output=True, text=True)
    assert shell.returncode == 0, shell.stderr
    assert f"{ours.mean:.1f}" in shell.stdout
    # A Gymnasium agent's folder loads in Python; the command line says where to play it.
    gym_model = a2c.A2C("Pendulum-v1", seed=0, **SMALL)
    gym_model.save(tmp_path / "gym")
    again = a2c.load(tmp_path / "gym", env="Pendulum-v1")
    assert np.array_equal(again.predict(np.ones(3), deterministic=True)[0], gym_model.predict(np.ones(3), deterministic=True)[0])
    again.learn(128)
    refused = subprocess.run([cli(), "eval", str(tmp_path / "gym")], capture_output=True, text=True)
    assert refused.returncode != 0 and "Python" in refused.stderr


def test_the_built_in_pendulum_trains_without_python_in_the_loop():
    model = a2c.A2C("pendulum", seed=0, progress_bar=False, n_envs=4, eval_every_steps=0)
    model.learn(2000)
    assert model.num_timesteps >= 2000 and len(model.episode_returns) >= 8


def interrupted_learning(script):
    """Runs the Python `script` in a subprocess, sends it SIGINT one second after it prints
    "started" (by then it is inside `learn`), and returns its exit status, standard output and
    standard error, and the seconds from the signal to its end (it is killed after 10)."""
    process = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(script)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A launcher that ignores SIGINT (a shell's background job) passes that on, and Python
        # then keeps Ctrl-C ignored; the child starts with the default, as in a terminal.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert process.stdout.readline().strip() == "started", process.stderr.read()
        time.sleep(1.0)
        process.send_signal(signal.SIGINT)
        sent = time.monotonic()
        try:
            out, err = process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            out, err = process.communicate()
            pytest.fail(f"still training 10 s after SIGINT: {err[-500:]}")
        return process.returncode, out, err, time.monotonic() - sent
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_ctrl_c_stops_learning_on_the_built_in_pendulum_within_a_second():
    status, _, err, seconds = interrupted_learning(
        """
        import a2c
        model = a2c.A2C("pendulum", seed=0, progress_bar=False)
        print("started", flush=True)
        model.learn(10**9)
        """
    )
    assert status != 0 and "KeyboardInterrupt" in err, err
    assert seconds < 2, f"{seconds:.1f} s from SIGINT to the end"


def test_an_interrupted_learn_on_the_built_in_pendulum_leaves_the_agent_as_it_was():
    status, out, err, seconds = interrupted_learning(
        """
        import numpy as np
        import a2c
        model = a2c.PPO("pendulum", seed=0, progress_bar=False, n_envs=2, n_steps=64, minibatch_size=64)
        model.learn(256)
        observations = np.random.default_rng(0).normal(size=(5, 3))
        before = (model.predict(observations, deterministic=True)[0], model.num_timesteps, model.episode_returns)
        print("started", flush=True)
        try:
            model.learn(10**9)
        except KeyboardInterrupt:
            after = (model.predict(observations, deterministic=True)[0], model.num_timesteps, model.episode_returns)
            kept = np.array_equal(after[0], before[0]) and after[1:] == before[1:]
            print("kept" if kept else "changed", flush=True)
        """
    )
    assert status == 0, err
    assert out.split() == ["kept"]  # after "started", which interrupted_learning read
    assert seconds < 2, f"{seconds:.1f} s from SIGINT to the end"


def folder_contents(folder):
    """Every file under `folder` (but its lock file) and its bytes."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != ".a2c.lock"
    }


def test_save_refuses_a_folder_that_is_not_an_a2c_run_and_leaves_it_untouched(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "config.toml").write_text("# my own settings\nlearning_rate = 3\n")
    (folder / "notes.txt").write_text("notes\n")
    before = folder_contents(folder)
    model = a2c.A2C("pendulum", seed=0, progress_bar=False)
    with pytest.raises(ValueError, match=re.escape(str(folder))) as refused:
        model.save(folder)
    assert "\n" not in str(refused.value)
    assert folder_contents(folder) == before
    assert not (folder / ".a2c.lock").exists(), "a refused folder gets no lock file"
    # A file where the folder should be is refused too.
    with pytest.raises(ValueError, match="is a file"):
        model.save(folder / "notes.txt")


def test_save_replaces_an_earlier_save_unless_overwrite_is_false(tmp_path):
    folder = tmp_path / "run"
    first = a2c.A2C("pendulum", seed=0, progress_bar=False)
    first.save(folder)
    written = folder_contents(folder)
    second = a2c.A2C("pendulum", seed=1, progress_bar=False, n_envs=2)
    with pytest.raises(ValueError, match="overwrite=True"):
        second.save(folder, overwrite=False)
    assert folder_contents(folder) == written
    with pytest.raises(TypeError, match="overwrite must be True or False"):
        second.save(folder, overwrite="yes")
    second.save(folder)
    assert a2c.load(folder).n_envs == 2
    # A new folder is made, parents included.
    first.save(tmp_path / "a" / "b")
    assert a2c.load(tmp_path / "a" / "b").n_envs == first.n_envs


def test_save_with_overwrite_replaces_a_command_line_run_whole(tmp_path):
    folder = tmp_path / "cli"
    trained = subprocess.run(
        [cli(), "train", "pendulum", "--preset", "a2c", "--max-steps", "2000", "--out", str(folder),
         "--set", "eval_every_steps=1000", "--set", "eval_episodes=2", "--set", "tensorboard=true"],
        capture_output=True,
        text=True,
    )
    assert trained.returncode == 0, trained.stderr
    old = {p.name for p in folder.iterdir()}
    assert {"best.safetensors", "best.json", "resume.safetensors", "tb"} <= old, old
    (folder / "notes.txt").write_text("kept\n")
    model = a2c.PPO("pendulum", seed=5, progress_bar=False, eval_every_steps=0, **{k: v for k, v in SMALL.items() if k != "progress_bar"})
    with pytest.raises(ValueError, match="overwrite=True"):
        model.save(folder, overwrite=False)
    model.save(folder)
    left = {p.name for p in folder.iterdir()}
    assert not {"best.safetensors", "best.json", "resume.safetensors", "tb"} & left, left
    assert {"config.toml", "checkpoint.safetensors", "checkpoint.json", "notes.txt"} <= left
    loaded = a2c.load(folder)
    assert isinstance(loaded, a2c.PPO) and loaded.n_envs == 2
    observations = np.random.default_rng(0).normal(size=(5, 3))
    assert np.array_equal(loaded.predict(observations, deterministic=True)[0], model.predict(observations, deterministic=True)[0])


@pytest.mark.parametrize(
    "settings, key",
    [
        (dict(n_envs=10**9), "n_envs"),
        (dict(actor_lr=-1e-3), "actor_lr"),
        (dict(critic_lr=0.0), "critic_lr"),
        (dict(n_steps=0), "n_steps"),
    ],
)
@pytest.mark.parametrize("env", ["pendulum", "Pendulum-v1"])
def test_settings_out_of_range_are_refused_when_the_agent_is_made(env, settings, key):
    with pytest.raises(ValueError, match=key):
        a2c.A2C(env, progress_bar=False, **settings)


class Unbounded(Recorder):
    """A Recorder whose action space has the bounds `low` and `high` (float32)."""

    def __init__(self, low, high):
        super().__init__()
        self.action_space = gym.spaces.Box(low, high, (1,), np.float32)


@pytest.mark.parametrize(
    "low, high",
    [
        (-np.inf, np.inf),
        (0.0, np.inf),
        (-np.finfo(np.float32).max, np.finfo(np.float32).max),
        (-1.0, np.finfo(np.float32).max),
    ],
)
def test_an_unbounded_action_space_is_refused_when_the_agent_is_made(low, high):
    with pytest.raises(ValueError, match="the action space must be bounded") as refused:
        a2c.A2C(lambda: Unbounded(low, high), **SMALL)
    assert "coordinate 0" in str(refused.value)
    with pytest.raises(ValueError, match="the action space must be bounded"):
        a2c._native.Bridge(SyncVectorEnv([lambda: Unbounded(low, high)], autoreset_mode=AutoresetMode.SAME_STEP))


def test_evaluations_without_an_eval_env_are_refused_when_the_agent_is_made():
    with pytest.raises(ValueError, match="eval_every_steps=1000: evaluations during training need an eval_env"):
        a2c.A2C(Recorder(), eval_every_steps=1000, progress_bar=False)
    vector = SyncVectorEnv([Recorder, Recorder], autoreset_mode=AutoresetMode.SAME_STEP)
    with pytest.raises(ValueError, match="eval_every_steps=1000"):
        a2c.A2C(vector, eval_every_steps=1000, progress_bar=False)
    # With an eval_env it is made and learns.
    model = a2c.A2C(Recorder(), eval_every_steps=64, eval_episodes=1, eval_env=Recorder, **{**SMALL, "n_envs": 1})
    model.learn(128)
    assert len(model.evaluations) >= 1
