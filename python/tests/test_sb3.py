"""Stable-Baselines3's interface: a quick-start script end to end, what each of SB3's keyword
arguments makes the agent do, continuing a run, callbacks that stop training, and the errors
of arguments this package does not take."""

import os

import gymnasium as gym
import numpy as np
import pytest

import a2c
from a2c import A2C, PPO
from a2c.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
    StopTrainingOnRewardThreshold,
)
from a2c.common.evaluation import evaluate_policy

# Small PPO runs on the built-in Pendulum (stepped in Rust): two environments, rollouts of
# 2 x 32 steps, minibatches of 32, two epochs.
TINY = dict(n_envs=2, n_steps=32, batch_size=32, n_epochs=2, progress_bar=False)


def weights(model):
    return {k: v.copy() for k, v in model.get_parameters()["policy"].items()}


def same(a, b):
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def trained(settings, steps=256, algorithm=PPO, env="pendulum"):
    model = algorithm("MlpPolicy", env, seed=3, **settings)
    model.learn(steps)
    return weights(model)


def test_an_sb3_quick_start_trains_saves_loads_continues_and_evaluates(tmp_path):
    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, progress_bar=False)
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    model.save(tmp_path / "ppo_pendulum")
    del model
    model = PPO.load(tmp_path / "ppo_pendulum", env=env)
    assert model.num_timesteps == 256
    model.learn(total_timesteps=128, reset_num_timesteps=False, progress_bar=False)
    assert model.num_timesteps == 384
    obs, _ = env.reset(seed=1)
    action, state = model.predict(obs, deterministic=True)
    assert state is None and action.dtype == env.action_space.dtype and action.shape == (1,)
    mean_reward, std_reward = evaluate_policy(model, env, n_eval_episodes=2)
    assert isinstance(mean_reward, float) and isinstance(std_reward, float)
    assert -2000 < mean_reward <= 0 and std_reward >= 0
    returns, lengths = evaluate_policy(model, env, n_eval_episodes=3, return_episode_rewards=True)
    assert len(returns) == 3 and lengths == [200, 200, 200]
    assert np.mean(returns) <= 0


def test_learning_rate_is_one_rate_for_actor_and_critic_and_its_schedule_runs():
    start = weights(PPO("MlpPolicy", "pendulum", seed=3, **TINY))
    def moved(after):
        return max(float(np.max(np.abs(after[k] - start[k]))) for k in start)

    # The rate scales every step (Adam's steps are about the rate in size), of the actor and
    # the critic alike; SB3's float is a constant rate.
    constant = trained(dict(TINY, learning_rate=3e-4))
    assert moved(trained(dict(TINY, learning_rate=1e-9))) < 1e-6 < moved(constant)
    assert same(constant, trained(dict(TINY, actor_lr=3e-4, critic_lr=3e-4, lr_schedule="constant")))
    assert same(constant, trained(dict(TINY, learning_rate=lambda progress: 3e-4)))
    linear = trained(dict(TINY, learning_rate=lambda progress: progress * 3e-4))
    assert same(linear, trained(dict(TINY, actor_lr=3e-4, critic_lr=3e-4, lr_schedule="linear")))
    assert not same(linear, constant)
    with pytest.raises(ValueError, match="learning_rate: a schedule runs here as a constant or linearly"):
        PPO("MlpPolicy", "pendulum", learning_rate=lambda p: 1e-3 * p**2)


@pytest.mark.parametrize(
    "sb3, native",
    [
        (dict(batch_size=16), dict(minibatch_size=16)),
        (dict(n_epochs=3), dict(ppo_epochs=3)),
        (dict(ent_coef=0.05), dict(entropy_coef=0.05)),
        (dict(vf_coef=0.1), dict(value_loss_coef=0.1)),
        (dict(clip_range=1e-4), dict(clip_range=1e-4)),
        (dict(clip_range=lambda p: 1e-4), dict(clip_range=1e-4)),
        (dict(use_sde=False), dict(policy_spread="log_std")),
        (dict(sde_sample_freq=-1), dict(sde_sample_freq=0)),
        (dict(policy_kwargs=dict(net_arch=dict(pi=[16], vf=[16]))), dict(hidden_layers=[16])),
        (dict(policy_kwargs=dict(activation_fn=type("Tanh", (), {}))), dict(hidden_activation="tanh")),
        (dict(policy_kwargs=dict(ortho_init=False)), dict(weight_init="torch_default", mean_init_scale=1.0)),
        (dict(policy_kwargs=dict(ortho_init=True)), dict(weight_init="orthogonal", mean_init_scale=0.01)),
    ],
)
def test_each_sb3_keyword_trains_as_the_config_key_it_names(sb3, native):
    native_tiny = dict(n_envs=2, n_steps=32, minibatch_size=32, ppo_epochs=2, progress_bar=False)
    base = dict(native_tiny)
    if "batch_size" in sb3:
        del base["minibatch_size"]
    if "n_epochs" in sb3:
        del base["ppo_epochs"]
    got = trained(dict(base, **sb3))
    assert same(got, trained(dict(native_tiny, **native)))
    # ... and the setting matters: without it the agent trains otherwise.
    assert not same(got, trained(native_tiny))


def test_batch_size_is_the_minibatch_and_n_steps_the_rollout_of_each_environment():
    rollouts = []

    class Count(BaseCallback):
        def _on_rollout_end(self):
            rollouts.append(self.num_timesteps)

    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, n_steps=50, batch_size=25, n_epochs=1, seed=0, progress_bar=False)
    model.learn(200, callback=Count())
    assert rollouts == [50, 100, 150, 200]
    assert "minibatch_size = 25" in model.config and "n_steps = 50" in model.config
    with pytest.raises(ValueError, match="minibatch_size"):
        PPO("MlpPolicy", env, n_steps=50, batch_size=0)


def test_policy_kwargs_set_the_layers_and_the_initial_log_std():
    model = PPO("MlpPolicy", "pendulum", policy_kwargs=dict(net_arch=[8, 4], log_std_init=-1.5), use_sde=False)
    params = model.get_parameters()["policy"]
    shapes = sorted(v.shape for v in params.values())
    assert (8, 4) in shapes or (4, 8) in shapes
    log_std = [v for k, v in params.items() if "log_std" in k]
    assert log_std and np.allclose(log_std[0], -1.5)
    with pytest.raises(ValueError, match="activation_fn=<class 'object'>: the hidden layers here are ReLU or Tanh"):
        PPO("MlpPolicy", "pendulum", policy_kwargs=dict(activation_fn=object))
    with pytest.raises(ValueError, match="policy_kwargs 'squash_output' is not supported"):
        PPO("MlpPolicy", "pendulum", policy_kwargs=dict(squash_output=True))
    with pytest.raises(TypeError, match="ortho_init must be True or False"):
        PPO("MlpPolicy", "pendulum", policy_kwargs=dict(ortho_init="no"))
    with pytest.raises(ValueError, match="pi equal to vf"):
        PPO("MlpPolicy", "pendulum", policy_kwargs=dict(net_arch=dict(pi=[8], vf=[16])))


def test_the_seed_decides_the_run_and_none_draws_one():
    assert same(trained(TINY), trained(TINY))
    other = PPO("MlpPolicy", "pendulum", seed=4, **TINY)
    other.learn(256)
    assert not same(weights(other), trained(TINY))
    unseeded = [PPO("MlpPolicy", "pendulum", seed=None, **TINY) for _ in range(2)]
    assert "seed = " in unseeded[0].config and unseeded[0].config != unseeded[1].config


def test_predict_draws_by_default_and_returns_the_action_space_s_dtype():
    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, seed=0)
    obs = np.array([1.0, 0.0, 0.5])
    draws = {float(model.predict(obs)[0][0]) for _ in range(5)}
    assert len(draws) > 1
    means = {float(model.predict(obs, deterministic=True)[0][0]) for _ in range(3)}
    assert len(means) == 1
    assert model.predict(obs)[0].dtype == np.float32
    batch, _ = model.predict(np.stack([obs, obs]), state=None, episode_start=np.array([True, False]))
    assert batch.shape == (2, 1) and batch.dtype == np.float32


def test_continuing_keeps_the_optimiser_the_schedule_and_the_step_count(tmp_path):
    def first():
        model = PPO("MlpPolicy", "pendulum", seed=3, **TINY)
        model.learn(192)
        return model

    straight = first()
    straight.learn(128, reset_num_timesteps=False)
    assert straight.num_timesteps == 320
    # The same through a save and a load: the run folder holds what the run continues from.
    saved = first()
    saved.save(tmp_path / "run")
    loaded = PPO.load(tmp_path / "run")
    assert loaded.num_timesteps == 192
    loaded.learn(128, reset_num_timesteps=False)
    assert loaded.num_timesteps == 320 and same(weights(loaded), weights(straight))
    assert [s for s, _ in loaded.episode_returns] == [s for s, _ in straight.episode_returns]
    # A fresh run from the same weights (SB3's default) counts from zero and learns otherwise.
    fresh = first()
    fresh.learn(128)
    assert fresh.num_timesteps == 128 and not same(weights(fresh), weights(straight))


def test_a_callback_returning_false_stops_training_at_the_end_of_its_rollout():
    seen = []

    class StopAfter(BaseCallback):
        def _on_step(self):
            seen.append((self.n_calls, self.num_timesteps, self.locals["rewards"].shape, self.locals["dones"].shape))
            return self.n_calls < 10

    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, progress_bar=False)
    before = weights(model)
    model.learn(10_000, callback=StopAfter())
    assert model.num_timesteps == 64
    assert seen[0] == (1, 1, (1,), (1,)) and seen[-1][:2] == (10, 10) and len(seen) == 10
    # The rollout's update was made and kept.
    assert not same(weights(model), before)


def test_a_callback_function_and_a_callback_list_are_called_and_any_stops():
    calls = {"f": 0, "list": 0}

    def count(locals_, globals_):
        calls["f"] += 1
        return True

    class Stop(BaseCallback):
        def _on_step(self):
            calls["list"] += 1
            return self.num_timesteps < 100

    model = A2C("MlpPolicy", gym.make("Pendulum-v1"), n_steps=20, seed=0, progress_bar=False)
    model.learn(1000, callback=[CallbackList([Stop()]), count])
    assert model.num_timesteps == 100 and calls == {"f": 100, "list": 100}
    model.learn(40, callback=count)
    assert model.num_timesteps == 40 and calls["f"] == 140


def test_the_checkpoint_callback_saves_loadable_runs_during_training(tmp_path):
    env = gym.make("Pendulum-v1")
    model = A2C("MlpPolicy", env, n_steps=25, seed=0, progress_bar=False)
    model.learn(100, callback=CheckpointCallback(save_freq=50, save_path=str(tmp_path / "logs"), name_prefix="ppo"))
    names = sorted(os.listdir(tmp_path / "logs"))
    assert names == ["ppo_100_steps", "ppo_50_steps"]
    # Saved at the 50th step, before that rollout's update: the weights and steps of the update before.
    at_50 = A2C.load(tmp_path / "logs" / "ppo_50_steps")
    assert at_50.num_timesteps == 25
    # It continues that run: its step count, and the learning-rate schedule of a run of 100
    # steps (here constant), not a run of its own from zero.
    at_50.set_env(env)
    at_50.learn(75, reset_num_timesteps=False)
    assert at_50.num_timesteps == 100


def test_a_save_during_training_continues_with_the_optimiser_and_schedule_of_that_moment(tmp_path):
    # A linear schedule over 200 steps: the save at step 100 and a continuation to 200 must
    # end where the run it was saved from ends, with its learning rate at zero.
    env = gym.make("Pendulum-v1")
    settings = dict(n_steps=50, batch_size=50, n_epochs=1, learning_rate=lambda p: 1e-3 * p, seed=0, progress_bar=False)

    class SaveAt100(BaseCallback):
        def _on_rollout_start(self):
            if self.num_timesteps == 100:
                self.model.save(tmp_path / "at100")

        def _on_step(self):
            return True

    whole = PPO("MlpPolicy", env, **settings)
    whole.learn(200, callback=SaveAt100())
    resumed = PPO.load(tmp_path / "at100", env=gym.make("Pendulum-v1"))
    assert resumed.num_timesteps == 100
    resumed.learn(100, reset_num_timesteps=False)
    assert resumed.num_timesteps == 200
    fresh = PPO.load(tmp_path / "at100", env=gym.make("Pendulum-v1"))
    fresh.learn(100)  # a run of its own: the schedule restarts at 1e-3
    assert fresh.num_timesteps == 100
    assert not same(weights(resumed), weights(fresh))


def test_eval_callback_with_a_reward_threshold_stops_at_the_first_evaluation(tmp_path):
    eval_env = gym.make("Pendulum-v1")
    stop = StopTrainingOnRewardThreshold(reward_threshold=-1e9, verbose=1)
    evaluate = EvalCallback(
        eval_env,
        callback_on_new_best=stop,
        n_eval_episodes=2,
        eval_freq=100,
        best_model_save_path=str(tmp_path / "best"),
        log_path=str(tmp_path / "logs"),
        verbose=0,
    )
    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=64, n_epochs=1, seed=0, progress_bar=False)
    model.learn(int(1e10), callback=evaluate)
    # The evaluation at step 100 falls in the second rollout, which ends at 128.
    assert model.num_timesteps == 128
    assert evaluate.evaluations_timesteps == [100] and evaluate.best_mean_reward > -1e9
    assert PPO.load(tmp_path / "best" / "best_model").num_timesteps == 64
    logged = np.load(tmp_path / "logs" / "evaluations.npz")
    assert list(logged["timesteps"]) == [100] and logged["results"].shape == (1, 2)
    high = StopTrainingOnRewardThreshold(reward_threshold=1e9)
    model.learn(256, callback=EvalCallback(eval_env, callback_on_new_best=high, n_eval_episodes=1, eval_freq=100, verbose=0))
    assert model.num_timesteps == 256


def test_callbacks_on_the_built_in_pendulum_are_refused():
    with pytest.raises(ValueError, match='callbacks need a Gymnasium environment: the built-in "pendulum"'):
        PPO("MlpPolicy", "pendulum").learn(100, callback=BaseCallback())


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: PPO("CnnPolicy", "pendulum"), "policy CnnPolicy: only \"MlpPolicy\""),
        (lambda: PPO("CnnPolicy"), "needs an environment"),
        (lambda: A2C("MlpPolicy", "pendulum", batch_size=64), "batch_size is not an argument of Stable-Baselines3's A2C"),
        (lambda: A2C("MlpPolicy", "pendulum", n_epochs=4), "n_epochs is not an argument of Stable-Baselines3's A2C"),
        (lambda: PPO("MlpPolicy", "pendulum", ent_coeff=0.1), "unexpected keyword argument 'ent_coeff'; did you mean ent_coef"),
        (lambda: PPO("MlpPolicy", "pendulum", entropy_coeff=0.1), "did you mean entropy_coef"),
        (lambda: PPO("MlpPolicy", "pendulum", ent_coef=0.1, entropy_coef=0.1), "both ent_coef .* and entropy_coef"),
        (lambda: PPO("MlpPolicy", "pendulum", target_kl=0.01), "PPO has no target_kl"),
        (lambda: PPO("MlpPolicy", "pendulum", device="cuda"), "device 'cuda': the learners run on the CPU"),
        (lambda: PPO("MlpPolicy", "pendulum", clip_range=lambda p: 0.2 * p), "clip_range: the clip range is constant"),
    ],
)
def test_arguments_this_package_does_not_take_are_refused_in_one_line(make, message):
    with pytest.raises((TypeError, ValueError), match=message) as raised:
        make()
    assert "\n" not in str(raised.value) and len(str(raised.value)) < 300


def test_load_is_a_class_method_that_checks_the_algorithm(tmp_path):
    A2C("MlpPolicy", "pendulum", n_envs=2, n_steps=8, progress_bar=False).save(tmp_path / "a2c_run.zip")
    assert isinstance(A2C.load(tmp_path / "a2c_run.zip"), A2C)
    assert isinstance(a2c.load(tmp_path / "a2c_run"), A2C)
    with pytest.raises(ValueError, match="was saved by A2C; load it with A2C.load"):
        PPO.load(tmp_path / "a2c_run")
    loaded = A2C.load(tmp_path / "a2c_run", verbose=1, tensorboard_log=tmp_path / "tb", print_system_info=True)
    assert loaded.verbose == 1 and loaded.tensorboard_log == str(tmp_path / "tb")
    with pytest.raises(TypeError, match="A2C.load got an unexpected keyword argument 'custom'"):
        A2C.load(tmp_path / "a2c_run", custom=1)


def test_set_parameters_takes_what_get_parameters_gives():
    source = PPO("MlpPolicy", "pendulum", seed=1, **TINY)
    source.learn(128)
    target = PPO("MlpPolicy", "pendulum", seed=2, **TINY)
    obs = np.ones(3)
    assert not np.array_equal(source.predict(obs, deterministic=True)[0], target.predict(obs, deterministic=True)[0])
    target.set_parameters(source.get_parameters())
    assert same(weights(target), weights(source))
    params = source.get_parameters()
    name = next(iter(params["policy"]))
    with pytest.raises(ValueError, match="has shape"):
        target.set_parameters({"policy": {name: np.zeros(3)}}, exact_match=False)
    with pytest.raises(ValueError, match="weights missing"):
        target.set_parameters({"policy": {name: params["policy"][name]}})


def test_get_env_and_set_env():
    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env)
    assert model.get_env() is env
    other = gym.make("Pendulum-v1")
    model.set_env(other)
    assert model.get_env() is other


class Drift(gym.Env):
    """A custom environment class (not registered with Gymnasium): reward 1 per step, ten
    steps per episode."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.t, self.resets = 0, 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.resets = 0, self.resets + 1
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.zeros(2, np.float32), 1.0, False, self.t >= 10, {}


def test_evaluate_on_a_custom_env_class_plays_the_model_s_own_environment():
    env = Drift()
    model = PPO("MlpPolicy", env, n_steps=20, batch_size=20, n_epochs=1, progress_bar=False)
    resets = env.resets
    result = a2c.evaluate(model, n_episodes=3)
    assert result.returns == [10.0, 10.0, 10.0] and env.resets == resets + 3
    assert evaluate_policy(model, env, n_eval_episodes=2) == (10.0, 0.0)


def test_verbose_prints_a_summary_every_log_interval_rollouts(capsys):
    model = A2C("MlpPolicy", gym.make("Pendulum-v1"), n_steps=10, verbose=1, progress_bar=False)
    model.learn(40, log_interval=2)
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("steps ")]
    assert [line.split(" |")[0] for line in lines] == ["steps 20", "steps 40"]


@pytest.mark.parametrize(
    "setting",
    [dict(gamma=0.8), dict(gae_lambda=0.5), dict(normalize_advantage=False), dict(n_steps=16), dict(sde_sample_freq=2)],
)
def test_sb3_keywords_named_as_the_config_keys_change_the_training(setting):
    # These are config keys too, with SB3's meaning; each one given changes what is learned.
    assert not same(trained(dict(TINY, **setting)), trained(TINY))


def test_ent_coef_rewards_the_policy_s_spread():
    # With a state-independent log std (use_sde=False), a large entropy bonus widens it.
    def log_std(ent_coef):
        model = PPO("MlpPolicy", "pendulum", seed=3, use_sde=False, ent_coef=ent_coef, learning_rate=1e-2, **TINY)
        model.learn(512)
        return float(np.mean([v for k, v in model.get_parameters()["policy"].items() if "log_std" in k][0]))

    assert log_std(1.0) > log_std(0.0) + 0.05


def test_vf_coef_zero_leaves_the_critic_untrained():
    model = PPO("MlpPolicy", "pendulum", seed=3, vf_coef=0.0, **TINY)
    before = weights(model)
    model.learn(256)
    after = weights(model)
    critic = [k for k in before if "critic" in k or "value" in k]
    assert critic, sorted(before)
    assert all(np.array_equal(before[k], after[k]) for k in critic)
    assert not all(np.array_equal(before[k], after[k]) for k in before)


def test_evaluate_policy_on_a_vector_env_splits_the_episodes_as_sb3_does():
    from a2c.common.env_util import make_vec_env

    env = make_vec_env(Drift, n_envs=3)
    model = PPO("MlpPolicy", env, n_steps=20, batch_size=20, n_epochs=1, progress_bar=False)
    returns, lengths = evaluate_policy(model, model.get_env(), n_eval_episodes=7, return_episode_rewards=True)
    assert returns == [10.0] * 7 and lengths == [10] * 7
    # gymnasium's default NEXT_STEP autoreset: the reset steps are not counted.
    plain = gym.vector.SyncVectorEnv([Drift, Drift])
    assert evaluate_policy(model, plain, n_eval_episodes=4, return_episode_rewards=True) == ([10.0] * 4, [10] * 4)


def test_sb3_s_vector_env_classes_make_environments_the_learners_step():
    from a2c.common.env_util import make_vec_env
    from a2c.common.vec_env import DummyVecEnv, SubprocVecEnv

    model = A2C("MlpPolicy", DummyVecEnv([lambda: gym.make("Pendulum-v1")] * 2), n_steps=8, progress_bar=False)
    model.learn(64)
    assert model.n_envs == 2 and model.num_timesteps == 64
    env = make_vec_env("Pendulum-v1", n_envs=2, vec_env_cls=SubprocVecEnv)
    try:
        model = A2C("MlpPolicy", env, n_steps=8, progress_bar=False, device="cpu")
        model.learn(64)
        assert model.num_timesteps == 64
    finally:
        env.close()


def test_tensorboard_log_gets_a_folder_per_run_and_a_continuing_run_appends(tmp_path):
    logs = tmp_path / "tb"
    model = PPO("MlpPolicy", "pendulum", seed=3, tensorboard_log=str(logs), **TINY)

    def events(run):
        files = list((logs / run / "tb").glob("events.out.tfevents.*"))
        assert len(files) == 1, files
        return files[0].read_bytes()

    model.learn(512)
    first = events("PPO_1")
    assert b"loss/actor" in first and b"episode/score" in first
    model.learn(256, tb_log_name="PPO")
    second = events("PPO_2")
    model.learn(1024, reset_num_timesteps=False)
    assert sorted(p.name for p in logs.iterdir()) == ["PPO_1", "PPO_2"]
    assert len(events("PPO_2")) > len(second)
    gym_model = A2C("MlpPolicy", gym.make("Pendulum-v1"), n_steps=8, tensorboard_log=logs, progress_bar=False)
    gym_model.learn(64, tb_log_name="pendulum_a2c")
    assert events("pendulum_a2c_1")
