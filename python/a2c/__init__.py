"""Fast advantage actor-critic (A2C) and PPO for continuous actions, in Rust, with
Stable-Baselines3's interface::

    import gymnasium as gym
    from a2c import PPO
    from a2c.common.evaluation import evaluate_policy

    env = gym.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, seed=0)
    model.learn(total_timesteps=100_000)
    model.save("runs/pendulum-ppo")           # a run folder, as the command line writes
    model = PPO.load("runs/pendulum-ppo", env=env)
    mean_reward, std_reward = evaluate_policy(model, env, n_eval_episodes=10)

A script written for Stable-Baselines3 (Box spaces) runs with ``stable_baselines3``
replaced by ``a2c`` in its imports: callbacks are in ``a2c.common.callbacks``,
``evaluate_policy`` in ``a2c.common.evaluation``, ``make_vec_env`` in
``a2c.common.env_util``, and ``DummyVecEnv`` and ``SubprocVecEnv`` (Gymnasium vector envs)
in ``a2c.common.vec_env``. Settings are Stable-Baselines3's keyword arguments or the TOML
keys of the presets (``presets/*.toml``), checked the same way:
``PPO("MlpPolicy", env, n_steps=512, ent_coef=0.01)``.
``"pendulum"`` (lower case) is the library's built-in Pendulum, stepped in Rust without
Python; its run folders work with ``a2c eval`` and ``a2c render``. Any other id is made with
``gymnasium.make``. ``a2c.evaluate`` gives a richer summary than ``evaluate_policy``.
"""

from __future__ import annotations

import difflib
import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv, VectorWrapper

# candle runs its CPU kernels on RAYON_NUM_THREADS threads (all cores by default); for these
# small networks one thread is several times faster, as the command line also chooses. Set
# before the native module starts its thread pool; a user's own choice is kept.
os.environ.setdefault("RAYON_NUM_THREADS", "1")

from . import _native  # noqa: E402
from .common.envpool import EnvPoolVecEnv, is_envpool  # noqa: E402

__all__ = ["A2C", "PPO", "load", "evaluate", "Evaluation", "BUILTIN_PENDULUM"]
__version__ = _native.__version__

#: The id of the built-in Pendulum (Gymnasium's Pendulum-v1, stepped in Rust).
BUILTIN_PENDULUM = "pendulum"

EnvLike = Union[str, gym.Env, Callable[[], gym.Env], VectorEnv]


def _check_box(space: gym.Space, what: str) -> gym.spaces.Box:
    """``space`` if it is a Box; otherwise a TypeError naming it."""
    if not isinstance(space, gym.spaces.Box):
        raise TypeError(
            f"unsupported {what} space {space!r}: the learners need gymnasium.spaces.Box "
            f"{what}s (continuous vectors); wrap the environment (for example "
            "gymnasium.wrappers.FlattenObservation for a Dict observation)"
        )
    return space


def _env_id(env: gym.Env) -> str:
    spec = getattr(env, "spec", None)
    return spec.id if spec is not None and spec.id else type(env.unwrapped).__name__


def _vector_id(env: VectorEnv) -> str:
    """The id of the environments of the vector env ``env`` (its class name if they have none)."""
    spec = getattr(env, "spec", None)
    if spec is not None and spec.id:
        return spec.id
    envs = getattr(env, "envs", None)
    if envs:
        return _env_id(envs[0])
    try:
        specs = env.get_attr("spec")
    except Exception:  # a vector env of the user's own, without get_attr
        specs = None
    if specs and specs[0] is not None and specs[0].id:
        return specs[0].id
    return type(env).__name__


@dataclass
class _Source:
    """Where an agent's environments come from."""

    env_id: str
    #: Makes one environment (None: the user gave one instance, or a vector env).
    factory: Optional[Callable[[], gym.Env]] = None
    #: The one environment instance the user gave.
    instance: Optional[gym.Env] = None
    #: The vector environment the user gave.
    vector: Optional[VectorEnv] = None

    @property
    def builtin(self) -> bool:
        return self.env_id == BUILTIN_PENDULUM and self.factory is None


def _source(env: EnvLike) -> _Source:
    if isinstance(env, str):
        if env == BUILTIN_PENDULUM:
            return _Source(env)
        return _Source(env, factory=lambda: gym.make(env))
    if is_envpool(env):
        pool = EnvPoolVecEnv(env)
        return _Source(pool.env_id, vector=pool)
    if isinstance(env, VectorEnv):
        mode = env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"the vector environment resets in mode {mode}; make it with "
                "autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP, so that every "
                "episode's final observation reaches the learner (for bootstrapping)"
            )
        return _Source(_vector_id(env), vector=env)
    if isinstance(env, gym.Env):
        return _Source(_env_id(env), instance=env)
    if callable(env):
        probe = env()
        if not isinstance(probe, gym.Env):
            raise TypeError(f"the environment factory returned {type(probe).__name__}, not a gymnasium.Env")
        env_id = _env_id(probe)
        probe.close()
        return _Source(env_id, factory=env)
    raise TypeError(f"expected a Gymnasium id, a gymnasium.Env, a factory or a vector env, not {type(env).__name__}")


#: Stable-Baselines3's keyword arguments of both algorithms, mapped in ``_sb3_settings``.
_SB3_COMMON = (
    "learning_rate", "n_steps", "gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm",
    "use_sde", "sde_sample_freq", "normalize_advantage",
)
#: PPO's own.
_SB3_PPO = ("batch_size", "n_epochs", "clip_range", "clip_range_vf")
#: A2C's own.
_SB3_A2C = ("use_rms_prop", "rms_prop_eps")
#: Stable-Baselines3 arguments this package does not have, with what to do instead.
_SB3_UNSUPPORTED = {
    "target_kl": "PPO here runs its n_epochs without early stopping",
    "rollout_buffer_class": "the rollout buffer is the library's own",
    "rollout_buffer_kwargs": "the rollout buffer is the library's own",
    "stats_window_size": "episode statistics are kept in full (episode_returns)",
    "_init_setup_model": "the model is always set up",
}
#: The pairs of an SB3 name and the config key it sets, for the error of giving both.
_SB3_TO_KEY = {
    "ent_coef": "entropy_coef", "vf_coef": "value_loss_coef", "batch_size": "minibatch_size",
    "n_epochs": "ppo_epochs", "rms_prop_eps": "rmsprop_eps", "use_sde": "policy_spread",
    "learning_rate": "actor_lr",
}


def _schedule(name: str, value: Any) -> "tuple[float, str]":
    """A float or a Stable-Baselines3 schedule (a function of the progress remaining, 1 at the
    start of training and 0 at its end) as ``(value at the start, "constant" or "linear")``;
    any other schedule is refused."""
    if not callable(value):
        return float(value), "constant"
    points = [float(value(p)) for p in (1.0, 0.75, 0.5, 0.25, 0.0)]
    start = points[0]
    if all(math.isclose(v, start, rel_tol=1e-9) for v in points):
        return start, "constant"
    linear = [start * p for p in (1.0, 0.75, 0.5, 0.25, 0.0)]
    if all(math.isclose(v, w, rel_tol=1e-6, abs_tol=1e-12) for v, w in zip(points, linear)):
        return start, "linear"
    raise ValueError(
        f"{name}: a schedule runs here as a constant or linearly to zero (lambda progress: "
        f"progress * {start:g}); this one gives {points[0]:g} at the start, {points[2]:g} "
        f"halfway and {points[4]:g} at the end"
    )


def _net_arch(value: Any) -> "list[int]":
    """``policy_kwargs["net_arch"]`` as the config's ``hidden_layers``."""
    if isinstance(value, dict):
        pi, vf = list(value.get("pi", [])), list(value.get("vf", []))
        extra = sorted(set(value) - {"pi", "vf"})
        if extra or pi != vf:
            raise ValueError(
                f"policy_kwargs net_arch={value!r}: the actor and the critic have layers of "
                "the same sizes here; give one list (net_arch=[64, 64]) or pi equal to vf"
            )
        value = pi
    if not isinstance(value, (list, tuple)) or not all(isinstance(n, (int, np.integer)) for n in value):
        raise ValueError(f"policy_kwargs net_arch={value!r}: expected a list of layer sizes, such as [64, 64]")
    return [int(n) for n in value]


def _activation(value: Any) -> str:
    """``policy_kwargs["activation_fn"]`` (``torch.nn.ReLU`` or ``torch.nn.Tanh``, the class,
    or its name) as the config's ``hidden_activation``; torch itself is not needed."""
    name = value if isinstance(value, str) else getattr(value, "__name__", repr(value))
    activation = {"relu": "relu", "tanh": "tanh"}.get(name.lower())
    if activation is None:
        raise ValueError(
            f"policy_kwargs activation_fn={value!r}: the hidden layers here are ReLU or Tanh "
            "(torch.nn.ReLU, torch.nn.Tanh)"
        )
    return activation


def _policy_kwargs(policy_kwargs: Optional[dict]) -> "dict[str, Any]":
    """Stable-Baselines3's ``policy_kwargs`` as config keys."""
    settings: "dict[str, Any]" = {}
    for key, value in (policy_kwargs or {}).items():
        if key == "net_arch":
            settings["hidden_layers"] = _net_arch(value)
        elif key == "log_std_init":
            settings["log_std_init"] = float(value)
        elif key == "activation_fn":
            settings["hidden_activation"] = _activation(value)
        elif key == "ortho_init":
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"policy_kwargs ortho_init must be True or False, not {value!r}")
            # False: torch's nn.Linear default everywhere, the action head included. True:
            # orthogonal layers of gain sqrt(2), value head 1, action head 0.01, as SB3's.
            settings["weight_init"] = "orthogonal" if value else "torch_default"
            settings["mean_init_scale"] = 0.01 if value else 1.0
        else:
            raise ValueError(
                f"policy_kwargs {key!r} is not supported: the policy is the library's Gaussian "
                "MLP, set by net_arch, activation_fn, ortho_init and log_std_init"
            )
    return settings


def _sb3_settings(algorithm: str, given: "dict[str, Any]") -> "dict[str, Any]":
    """The config keys of Stable-Baselines3's keyword arguments ``given``, with SB3's
    meaning; the config keys among ``given`` pass through."""
    settings: "dict[str, Any]" = {}
    own = _SB3_PPO if algorithm == "ppo" else _SB3_A2C
    other = _SB3_A2C if algorithm == "ppo" else _SB3_PPO
    name = algorithm.upper()
    for key, value in given.items():
        mapped = _SB3_TO_KEY.get(key)
        if mapped is not None and mapped in given:
            raise TypeError(f"{name} got both {key} (Stable-Baselines3's name) and {mapped}; give one")
        if key in _SB3_UNSUPPORTED:
            raise TypeError(f"{name} has no {key}: {_SB3_UNSUPPORTED[key]}")
        if key in other:
            hint = {
                "batch_size": "A2C updates once on each whole rollout (n_steps x n_envs transitions)",
                "n_epochs": "A2C makes one gradient step per rollout",
                "clip_range": "A2C does not clip",
                "clip_range_vf": "A2C does not clip",
            }.get(key, f"it is {'A2C' if algorithm == 'ppo' else 'PPO'}'s")
            raise TypeError(f"{key} is not an argument of Stable-Baselines3's {name}: {hint}")
        if key == "learning_rate":
            rate, schedule = _schedule(key, value)
            settings.update(actor_lr=rate, critic_lr=rate, lr_schedule=schedule)
        elif key == "clip_range":
            rate, schedule = _schedule(key, value)
            if schedule != "constant":
                raise ValueError("clip_range: the clip range is constant here; give a float")
            settings["clip_range"] = rate
        elif key == "clip_range_vf":
            if value is not None:
                rate, schedule = _schedule(key, value)
                if schedule != "constant":
                    raise ValueError("clip_range_vf: the value clip range is constant here; give a float")
                settings["clip_range_vf"] = rate
        elif key == "ent_coef":
            settings["entropy_coef"] = float(value)
        elif key == "vf_coef":
            settings["value_loss_coef"] = float(value)
        elif key == "batch_size":
            settings["minibatch_size"] = value
        elif key == "n_epochs":
            settings["ppo_epochs"] = value
        elif key == "use_sde":
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"use_sde must be True or False, not {value!r}")
            settings["policy_spread"] = "state_dependent" if value else "log_std"
        elif key == "sde_sample_freq":
            # SB3's -1: one exploration matrix per rollout, the config's 0.
            settings["sde_sample_freq"] = 0 if int(value) == -1 else value
        elif key == "use_rms_prop":
            settings["optimizer"] = "rmsprop" if value else "adam"
        elif key == "rms_prop_eps":
            settings["rmsprop_eps"] = value
        elif key in own or key in _SB3_COMMON or key in _setting_names():
            settings[key] = value
        else:
            raise UnknownKeywordError(_unknown_keyword(name, key, own))
    return settings


_SETTING_NAMES: "list[str]" = []


def _setting_names() -> "list[str]":
    """The config keys (every keyword argument beyond Stable-Baselines3's)."""
    if not _SETTING_NAMES:
        _SETTING_NAMES.extend(_native.setting_names())
    return _SETTING_NAMES


class UnknownKeywordError(TypeError, ValueError):
    """A keyword argument that is neither Stable-Baselines3's nor a config key: a TypeError,
    as Python's own for an unexpected keyword argument, and a ValueError, as every other
    bad setting here."""


#: Near-misses difflib does not find: SB3's and the config's names of one setting.
_ALIASES = {"entropy": ("ent_coef", "entropy_coef"), "ent": ("ent_coef", "entropy_coef")}


def _unknown_keyword(name: str, key: str, own: Sequence[str]) -> str:
    """The one-line error of an unknown keyword argument ``key``, with the nearest names."""
    known = list(_SB3_COMMON) + list(own) + _setting_names() + [
        "policy_kwargs", "verbose", "tensorboard_log", "seed", "device", "n_envs", "preset",
        "vectorization", "eval_env", "progress_bar",
    ]
    known = list(dict.fromkeys(known))
    near = difflib.get_close_matches(key, known, n=2, cutoff=0.6)
    for stem, names in _ALIASES.items():
        if key.startswith(stem):
            near = list(dict.fromkeys(near + list(names)))[:2]
    hint = f"; did you mean {' or '.join(near)}?" if near else ""
    return f"{name} got an unexpected keyword argument {key!r}{hint}"


def _policy_and_env(name: str, policy: Any, env: Optional[EnvLike]) -> EnvLike:
    """The environment of ``PPO("MlpPolicy", env)`` or of the one-argument ``PPO(env)``;
    a policy other than ``"MlpPolicy"`` is refused."""
    if env is None:
        if isinstance(policy, str) and policy.endswith("Policy"):
            raise TypeError(f'{name}({policy!r}) needs an environment: {name}("MlpPolicy", env)')
        if policy is None:
            raise TypeError(f'{name} needs an environment: {name}("MlpPolicy", env)')
        return policy
    if policy != "MlpPolicy":
        shown = policy if isinstance(policy, str) else getattr(policy, "__name__", None) or repr(policy)
        raise ValueError(
            f"policy {shown}: only \"MlpPolicy\" (the Gaussian MLP actor-critic for Box "
            "spaces) is supported"
        )
    return env


class _Agent:
    """What A2C and PPO share; see the classes' documentation."""

    #: The algorithm and the default preset of the class.
    algorithm = ""

    def __init__(
        self,
        policy: Any = None,
        env: Optional[EnvLike] = None,
        *,
        preset: Optional[str] = None,
        seed: Optional[int] = 0,
        n_envs: Optional[int] = None,
        vectorization: str = "sync",
        eval_env: Optional[EnvLike] = None,
        progress_bar: bool = True,
        policy_kwargs: Optional[dict] = None,
        verbose: int = 0,
        tensorboard_log: Optional[str] = None,
        device: str = "auto",
        **settings: Any,
    ):
        name = type(self).__name__
        env = _policy_and_env(name, policy, env)
        if vectorization not in ("sync", "async"):
            raise ValueError(f'vectorization must be "sync" or "async", not {vectorization!r}')
        if device not in ("auto", "cpu"):
            raise ValueError(f"device {device!r}: the learners run on the CPU; give \"cpu\" or \"auto\"")
        if seed is None:
            seed = int.from_bytes(os.urandom(4), "little")
        settings = _sb3_settings(self.algorithm, settings)
        settings.update(_policy_kwargs(policy_kwargs))
        self.verbose = int(verbose)
        self.tensorboard_log = None if tensorboard_log is None else os.fspath(tensorboard_log)
        self._source = _source(env)
        self._vectorization = vectorization
        self._progress_bar = progress_bar
        self._learning: Optional[_CallbackVectorEnv] = None
        self._eval_factory = None
        if eval_env is not None:
            eval_source = _source(eval_env)
            self._eval_factory = eval_source.factory or (lambda: eval_source.instance)
        elif self._source.factory is not None:
            self._eval_factory = self._source.factory
        assignments: "list[tuple[str, Any]]" = [("algorithm", self.algorithm), ("seed", seed)]
        source = self._source
        if source.vector is not None:
            n_envs = source.vector.num_envs
        elif source.instance is not None:
            if n_envs not in (None, 1):
                raise ValueError(
                    "one environment instance gives n_envs=1; pass a Gymnasium id or a factory "
                    f"(a function that makes the environment) for n_envs={n_envs}"
                )
            n_envs = 1
        if n_envs is not None:
            assignments.append(("n_envs", n_envs))
        if not source.builtin:
            settings.setdefault("eval_every_steps", 0)
        assignments += list(settings.items())
        preset = preset or self.algorithm
        self._action_space: Optional[gym.spaces.Box] = None
        if source.builtin:
            self._native = _native.Agent(preset, assignments, BUILTIN_PENDULUM)
            return
        probe = source.vector or source.instance or source.factory()
        observation_space = probe.single_observation_space if source.vector else probe.observation_space
        action_space = probe.single_action_space if source.vector else probe.action_space
        observation_space = _check_box(observation_space, "observation")
        action_space = _check_box(action_space, "action")
        if probe is not source.vector and probe is not source.instance:
            probe.close()
        self._native = _native.Agent(
            preset,
            assignments,
            source.env_id,
            int(np.prod(observation_space.shape)),
            [float(x) for x in np.ravel(action_space.low)],
            [float(x) for x in np.ravel(action_space.high)],
        )
        self._action_space = action_space
        every = self._native.eval_every_steps
        if every > 0 and self._eval_factory is None:
            raise ValueError(
                f"eval_every_steps={every}: evaluations during training need an eval_env (an id, "
                "an env or a factory) when the agent is given an environment instance or a "
                "vector env; pass eval_env=..., or eval_every_steps=0 for none"
            )

    @classmethod
    def _from_native(cls, native: Any) -> "_Agent":
        agent = cls.__new__(cls)
        agent._native = native
        agent._source = _Source(native.env_id)
        agent._vectorization = "sync"
        agent._progress_bar = True
        agent._eval_factory = None
        agent._action_space = None
        agent._learning = None
        agent.verbose = 0
        agent.tensorboard_log = None
        return agent

    # The run -------------------------------------------------------------------------

    def learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        log_interval: Optional[int] = None,
        tb_log_name: Optional[str] = None,
        reset_num_timesteps: bool = True,
        progress_bar: Optional[bool] = None,
    ) -> "_Agent":
        """Trains for ``total_timesteps`` steps (over all environments) and returns the agent.

        :param total_timesteps: the environment steps of this call.
        :param callback: a ``a2c.common.callbacks.BaseCallback``, a list of them, or a
            function ``f(locals, globals) -> bool``, called after every step of the vector
            environment (Gymnasium environments only); one returning False stops training
            at the end of the rollout in progress, after its update.
        :param log_interval: with ``verbose=1``, a summary line every ``log_interval``
            rollouts (default: Stable-Baselines3's, 1 for PPO and 100 for A2C).
        :param tb_log_name: with ``tensorboard_log``, the name of this run's TensorBoard
            folder, ``{tensorboard_log}/{tb_log_name}_{N}`` as in Stable-Baselines3 (default:
            the class name, "PPO" or "A2C"); N counts up from 1 with every run, and a
            continuing learn (``reset_num_timesteps=False``) writes into the last one.
        :param reset_num_timesteps: True (the default) starts a run of its own from the
            current weights: the steps count from zero, the optimiser starts afresh and the
            learning-rate schedule runs over ``total_timesteps``. False continues the last
            run (or the saved one of a loaded agent): step count, optimiser moments, reward
            statistics and records go on, and the schedule runs to the new total, as
            Stable-Baselines3 does.
        :param progress_bar: show a progress bar (default: the agent's ``progress_bar``).
        :return: the agent.

        The environments are reset with the seed at the start of every call. The GIL is
        released while the learner computes; Ctrl-C raises KeyboardInterrupt and leaves the
        agent as it was.
        """
        total_timesteps = int(total_timesteps)
        if total_timesteps <= 0:
            raise ValueError(f"total_timesteps must be positive, not {total_timesteps}")
        if not isinstance(reset_num_timesteps, (bool, np.bool_)):
            raise TypeError(f"reset_num_timesteps must be True or False, not {reset_num_timesteps!r}")
        show = self._progress_bar if progress_bar is None else bool(progress_bar)
        continue_run = not reset_num_timesteps
        tensorboard = self._tensorboard_dir(tb_log_name, continue_run)
        from .common.callbacks import _as_callback

        callback = _as_callback(callback)
        source = self._source
        if source.builtin:
            if callback is not None:
                raise ValueError(
                    'callbacks need a Gymnasium environment: the built-in "pendulum" steps in '
                    'Rust without Python; use "Pendulum-v1"'
                )
            self._native.learn(total_timesteps, progress_bar=show, continue_run=continue_run, tensorboard=tensorboard)
            self._log_summary()
            return self
        if source.factory is None and source.instance is None and source.vector is None:
            raise ValueError("this agent was loaded without its environment; give it one with set_env(env)")
        envs, owned = self._vector_env()
        start = self.num_timesteps if continue_run else 0
        if log_interval is None:
            log_interval = 1 if self.algorithm == "ppo" else 100
        wrapped = _CallbackVectorEnv(envs, self, callback, start, int(log_interval), self._native.n_steps)
        self._learning = wrapped
        try:
            if callback is not None:
                callback.init_callback(self)
                callback.on_training_start(locals(), globals())
            self._native.learn(
                total_timesteps,
                wrapped,
                self._eval_factory,
                progress_bar=show,
                continue_run=continue_run,
                should_stop=(lambda: wrapped.stopped) if callback is not None else None,
                live=callback is not None,
                tensorboard=tensorboard,
            )
        finally:
            self._learning = None
            if owned:
                envs.close()
        if callback is not None:
            callback.on_training_end()
        self._log_summary()
        return self

    def _tensorboard_dir(self, tb_log_name: Optional[str], continue_run: bool) -> Optional[str]:
        """The TensorBoard folder of a ``learn``, as Stable-Baselines3 names it (None without
        ``tensorboard_log``)."""
        if self.tensorboard_log is None:
            return None
        name = tb_log_name or type(self).__name__
        latest = 0
        if os.path.isdir(self.tensorboard_log):
            for entry in os.listdir(self.tensorboard_log):
                stem, _, number = entry.rpartition("_")
                if stem == name and number.isdigit():
                    latest = max(latest, int(number))
        number = max(latest, 1) if continue_run else latest + 1
        return os.path.join(self.tensorboard_log, f"{name}_{number}")

    def _log_summary(self) -> None:
        if self.verbose >= 1:
            returns = [r for _, r in self.episode_returns[-100:]]
            mean = f"{np.mean(returns):.1f}" if returns else "n/a"
            print(f"{type(self).__name__}: {self.num_timesteps} steps, mean return of the last {len(returns)} episodes {mean}")

    def _vector_env(self) -> "tuple[VectorEnv, bool]":
        """The vector environment to learn on, and whether this call made it."""
        source = self._source
        if source.vector is not None:
            return source.vector, False
        if source.instance is not None:
            instance = source.instance
            return SyncVectorEnv([lambda: instance], autoreset_mode=AutoresetMode.SAME_STEP), False
        n = self.n_envs
        kind = AsyncVectorEnv if self._vectorization == "async" else SyncVectorEnv
        return kind([source.factory] * n, autoreset_mode=AutoresetMode.SAME_STEP), True

    def set_env(self, env: EnvLike, force_reset: bool = True) -> None:
        """Gives the agent the environment to learn on (spaces as the saved ones).

        :param env: a Gymnasium id, a ``gymnasium.Env``, a factory or a vector env.
        :param force_reset: accepted for Stable-Baselines3's scripts; every ``learn`` resets
            its environments.
        """
        source = _source(env)
        if source.env_id != self.env_id and not source.builtin:
            warnings.warn(f"the agent was trained on {self.env_id}, not {source.env_id}")
        self._source = source
        self._eval_factory = source.factory
        if not source.builtin:
            probe = source.vector or source.instance
            if probe is not None:
                space = probe.single_action_space if source.vector else probe.action_space
                self._action_space = _check_box(space, "action")

    def get_env(self) -> Optional[Union[gym.Env, VectorEnv]]:
        """The environment the agent learns on, as it was given: a ``gymnasium.Env`` or a
        vector env; for an id or a factory, a fresh environment of it; None for a loaded
        agent without one, or the built-in Pendulum."""
        source = self._source
        if source.vector is not None:
            return source.vector
        if source.instance is not None:
            return source.instance
        if source.factory is not None:
            return source.factory()
        return None

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> "tuple[np.ndarray, None]":
        """The action for ``observation`` (or one per row of a batch), in the action space's
        bounds and dtype (float32 where the space is not known).

        :param observation: one observation or a batch of them.
        :param state: Stable-Baselines3's recurrent state; the policy has none (ignored).
        :param episode_start: ignored, as ``state``.
        :param deterministic: the mean action; otherwise (the default, as Stable-Baselines3)
            a draw from the policy.
        :return: the action(s) and None (the recurrent state).
        """
        observation = np.asarray(observation, dtype=np.float64)
        single = observation.ndim == 1
        rows = np.ascontiguousarray(observation.reshape(1, -1) if single else observation.reshape(len(observation), -1))
        actions = self._native.predict(rows, bool(deterministic))
        low, high = self._bounds()
        actions = low + (np.clip(actions, -1.0, 1.0) + 1.0) * 0.5 * (high - low)
        dtype = self._action_space.dtype if self._action_space is not None else np.float32
        actions = actions.astype(dtype)
        return (actions[0] if single else actions), None

    def export_onnx(self, path: str) -> None:
        """Writes the deterministic policy to the ONNX file ``path``: input ``observation``
        (batch, observation size), output ``action`` (batch, action size), both float32. The
        graph holds everything ``predict(obs, deterministic=True)`` does: the observation
        normalisation, the network, the clip to the action bounds and the mapping onto the
        Box bounds, so that an ONNX runtime needs no code of this package::

            import onnxruntime
            session = onnxruntime.InferenceSession(path)
            actions = session.run(None, {"observation": obs.astype(np.float32)})[0]
        """
        self._native.export_onnx(str(path))

    def _bounds(self) -> "tuple[np.ndarray, np.ndarray]":
        low, high = self._native.action_bounds
        return np.asarray(low), np.asarray(high)

    def save(self, path: Union[str, "os.PathLike[str]"], overwrite: bool = True) -> None:
        """Writes the run folder ``path`` (Stable-Baselines3 writes ``path.zip``; a ``.zip``
        ending is dropped here): config.toml, checkpoint.safetensors and checkpoint.json
        (best.* where the last learn evaluated), resume.safetensors (what
        ``learn(reset_num_timesteps=False)`` continues after a load), scores.csv, evals.csv
        and learning_curve.png, each file atomically; ``load`` reads it back.

        ``path`` is made if it does not exist; an earlier a2c run there (a ``save`` or an
        ``a2c train``) is replaced, as Stable-Baselines3's ``save`` overwrites, its files
        removed and any others kept; ``overwrite=False`` refuses it instead. A folder of
        other files, a file, or a folder another process is writing raises ValueError and is
        left as it was.
        """
        if not isinstance(overwrite, (bool, np.bool_)):
            raise TypeError(f"overwrite must be True or False, not {overwrite!r}")
        self._native.save(_folder(path), bool(overwrite))

    @classmethod
    def load(
        cls,
        path: Union[str, "os.PathLike[str]"],
        env: Optional[EnvLike] = None,
        device: str = "auto",
        **kwargs: Any,
    ) -> "_Agent":
        """The agent saved in the run folder ``path`` (by ``save`` or ``a2c train``).

        :param path: the folder (a ``.zip`` ending is dropped, as ``save`` drops it).
        :param env: what a further ``learn`` steps (see ``set_env``); optional.
        :param device: "auto" or "cpu".
        :param kwargs: ``verbose``, ``tensorboard_log`` and ``progress_bar`` of the loaded
            agent (Stable-Baselines3's ``load`` sets attributes so); ``force_reset`` and
            ``print_system_info`` are accepted and change nothing.
        :return: the agent, with its step count (``num_timesteps``).
        """
        attributes = {}
        for key, value in kwargs.items():
            if key in ("verbose", "tensorboard_log", "progress_bar"):
                attributes[key] = value
            elif key not in ("force_reset", "print_system_info"):
                raise TypeError(f"{cls.__name__}.load got an unexpected keyword argument {key!r}")
        if device not in ("auto", "cpu"):
            raise ValueError(f"device {device!r}: the learners run on the CPU; give \"cpu\" or \"auto\"")
        native = _native.Agent.load(_folder(path))
        kind = PPO if native.algorithm == "ppo" else A2C
        if cls is not _Agent and kind is not cls:
            raise ValueError(f"{os.fspath(path)} was saved by {kind.__name__}; load it with {kind.__name__}.load or a2c.load")
        agent = kind._from_native(native)
        agent.verbose = int(attributes.get("verbose", 0))
        if attributes.get("tensorboard_log") is not None:
            agent.tensorboard_log = os.fspath(attributes["tensorboard_log"])
        agent._progress_bar = bool(attributes.get("progress_bar", True))
        if env is not None:
            agent.set_env(env)
        return agent

    def get_parameters(self) -> "dict[str, dict[str, np.ndarray]]":
        """The network's weights: ``{"policy": {name: array}}``, as Stable-Baselines3 nests
        them (the optimiser's state is not included)."""
        return {"policy": dict(self._native.parameters())}

    def set_parameters(
        self,
        load_path_or_dict: Union[str, "os.PathLike[str]", "dict[str, Any]"],
        exact_match: bool = True,
        device: str = "auto",
    ) -> None:
        """Sets the network's weights from ``get_parameters``'s dictionary (or its
        ``"policy"`` entry), or from a saved run folder; ``exact_match`` requires every
        weight."""
        if isinstance(load_path_or_dict, dict):
            params = load_path_or_dict.get("policy", load_path_or_dict)
        else:
            params = _native.Agent.load(_folder(load_path_or_dict)).parameters()
        self._native.set_parameters(dict(params), bool(exact_match))

    # What the agent is ---------------------------------------------------------------

    @property
    def env_id(self) -> str:
        """The environment's id (``"pendulum"``: the built-in one)."""
        return self._native.env_id

    @property
    def config(self) -> str:
        """Every setting, as the TOML of the run folder's config.toml."""
        return self._native.config_toml

    @property
    def n_envs(self) -> int:
        """Environments stepped together."""
        return self._native.n_envs

    @property
    def n_steps(self) -> int:
        """Steps of each environment per rollout."""
        return self._native.n_steps

    @property
    def num_timesteps(self) -> int:
        """Steps of the run so far: of the last ``learn``, and of the runs it continued
        (``reset_num_timesteps=False``); a loaded agent's, those it was saved with. During
        ``learn`` (in a callback) the steps taken so far."""
        if self._learning is not None:
            return self._learning.num_timesteps
        return self._native.num_timesteps

    @property
    def episode_returns(self) -> "list[tuple[int, float]]":
        """``(steps, return)`` of every training episode of the run: the learning curve."""
        return self._native.episodes

    @property
    def evaluations(self) -> "list[tuple[int, float, Optional[float]]]":
        """``(steps, mean return, standard error)`` of the evaluations during the run."""
        return self._native.evaluations

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.env_id!r}, steps={self.num_timesteps})"


def _folder(path: Union[str, "os.PathLike[str]"]) -> str:
    """The run folder of ``save(path)`` and ``load(path)``: ``path`` without a ``.zip``."""
    path = os.fspath(path)
    return path[: -len(".zip")] if path.endswith(".zip") else path


class _CallbackVectorEnv(VectorWrapper):
    """The vector environment a ``learn`` steps: it counts the steps, calls the callback
    after each, and prints the summary of ``verbose=1`` every ``log_interval`` rollouts."""

    def __init__(self, env: VectorEnv, model: _Agent, callback: Any, start: int, log_interval: int, n_steps: int):
        super().__init__(env)
        self.model, self.callback = model, callback
        self.num_timesteps = start
        self.stopped = False
        self.log_interval, self.n_steps = max(1, log_interval), n_steps
        self.calls = 0
        self.returns = np.zeros(env.num_envs)
        self.finished: "list[float]" = []

    def step(self, actions: Any) -> Any:
        if self.callback is not None and not self.stopped and self.calls % self.n_steps == 0:
            self.callback.on_rollout_start()
        result = self.env.step(actions)
        new_obs, rewards, terminated, truncated, infos = result
        self.calls += 1
        self.num_timesteps += self.num_envs
        dones = np.logical_or(terminated, truncated)
        self.returns += rewards
        for i in np.flatnonzero(dones):
            self.finished.append(float(self.returns[i]))
            self.returns[i] = 0.0
        if self.callback is not None and not self.stopped:
            self.callback.update_locals(
                {"actions": actions, "new_obs": new_obs, "rewards": rewards, "dones": dones, "infos": infos}
            )
            if self.callback.on_step() is False:
                self.stopped = True
        if self.calls % self.n_steps == 0:
            if self.callback is not None and not self.stopped:
                self.callback.on_rollout_end()
            rollouts = self.calls // self.n_steps
            if self.model.verbose >= 1 and rollouts % self.log_interval == 0:
                recent = self.finished[-100:]
                mean = f"{np.mean(recent):.1f}" if recent else "n/a"
                print(f"steps {self.num_timesteps} | rollouts {rollouts} | episodes {len(self.finished)} | mean return {mean}")
        return result


class A2C(_Agent):
    """Synchronous advantage actor-critic, with Stable-Baselines3's interface.

    ``A2C("MlpPolicy", env, ...)``; ``A2C(env, ...)`` is the same. ``env`` is a Gymnasium
    id, a ``gymnasium.Env``, a factory (a function that makes one) or a vector env (with
    ``autoreset_mode=SAME_STEP``); ``"pendulum"`` is the built-in Pendulum, stepped in Rust.

    Stable-Baselines3's keyword arguments mean what they mean there: ``learning_rate`` (a
    float, constant, or a schedule that is constant or linear to zero; one rate for actor
    and critic), ``n_steps`` (per environment), ``gamma``, ``gae_lambda``, ``ent_coef``,
    ``vf_coef``, ``max_grad_norm``, ``use_rms_prop``, ``rms_prop_eps``, ``use_sde``,
    ``sde_sample_freq`` (-1: one draw per rollout), ``normalize_advantage``,
    ``policy_kwargs=dict(net_arch=[64, 64], activation_fn=nn.Tanh, ortho_init=False,
    log_std_init=0.0)``,
    ``verbose``, ``seed``
    (None: a random one), ``tensorboard_log`` (a folder: each ``learn`` writes its
    scalars into ``{tensorboard_log}/{tb_log_name}_{N}/tb/``) and ``device`` ("cpu" or
    "auto"). ``batch_size``, ``n_epochs`` and ``clip_range`` are PPO's, refused here.

    A keyword argument not given keeps the value of the preset (``presets/a2c.toml``), not
    Stable-Baselines3's default: 16 environments of 8 steps, Adam, gSDE, normalised
    observations and rewards, a learning rate falling linearly to zero. Any config key
    (``entropy_coef``, ``n_envs``, ...) may be given too; ``preset`` picks another preset.
    ``eval_env`` and the config's ``eval_every_steps`` evaluate during training;
    ``vectorization="async"`` steps the environments in subprocesses.

    Bad input is refused here, before any training, with a one-line ValueError or
    TypeError: an unknown keyword (with the nearest names), a setting out of its range, a
    non-Box space, an unbounded action space.
    """

    algorithm = "a2c"


class PPO(_Agent):
    """Proximal policy optimisation, with Stable-Baselines3's interface.

    ``PPO("MlpPolicy", env, ...)``; ``PPO(env, ...)`` is the same. ``env`` is a Gymnasium
    id, a ``gymnasium.Env``, a factory (a function that makes one) or a vector env (with
    ``autoreset_mode=SAME_STEP``); ``"pendulum"`` is the built-in Pendulum, stepped in Rust.

    Stable-Baselines3's keyword arguments mean what they mean there: ``learning_rate`` (a
    float, constant, or a schedule that is constant or linear to zero; one rate for actor
    and critic), ``n_steps`` (per environment), ``batch_size`` (the minibatch, in
    transitions), ``n_epochs``, ``gamma``, ``gae_lambda``, ``clip_range`` (a float or a
    constant schedule), ``clip_range_vf``, ``ent_coef``, ``vf_coef``, ``max_grad_norm``,
    ``use_sde``, ``sde_sample_freq`` (-1: one draw per rollout), ``normalize_advantage``,
    ``policy_kwargs=dict(net_arch=[64, 64], activation_fn=nn.Tanh, ortho_init=False,
    log_std_init=0.0)``,
    ``verbose``, ``seed``
    (None: a random one), ``tensorboard_log`` (a folder: each ``learn`` writes its
    scalars into ``{tensorboard_log}/{tb_log_name}_{N}/tb/``) and ``device`` ("cpu" or
    "auto"). ``target_kl`` is refused.

    A keyword argument not given keeps the value of the preset (``presets/ppo.toml``), not
    Stable-Baselines3's default: 4 environments of 1024 steps, minibatches of 256, ten
    epochs, gSDE, normalised observations and rewards, a learning rate of 1e-3 falling
    linearly to zero. Any config key (``entropy_coef``, ``minibatch_size``, ...) may be
    given too; ``preset`` picks another preset. ``eval_env`` and the config's
    ``eval_every_steps`` evaluate during training; ``vectorization="async"`` steps the
    environments in subprocesses.

    Bad input is refused here, before any training, with a one-line ValueError or
    TypeError: an unknown keyword (with the nearest names), a setting out of its range, a
    non-Box space, an unbounded action space.
    """

    algorithm = "ppo"


def load(path: Union[str, "os.PathLike[str]"], env: Optional[EnvLike] = None) -> _Agent:
    """The agent saved in the run folder ``path`` (by ``save`` or ``a2c train pendulum``), as an
    A2C or PPO per its config; ``env`` (optional) is what a further ``learn`` steps."""
    return _Agent.load(path, env)


@dataclass
class Evaluation:
    """The returns of an evaluation and their summary."""

    #: Every episode's return.
    returns: "list[float]" = field(repr=False)
    #: Mean return.
    mean: float = 0.0
    #: Standard deviation of the returns (ddof 0: the spread of the episodes).
    std: float = 0.0
    #: Standard error of the mean (ddof 1 over the square root of the episodes); nan for one.
    stderr: float = float("nan")

    @classmethod
    def of(cls, returns: Sequence[float]) -> "Evaluation":
        values = np.asarray(returns, dtype=np.float64)
        stderr = float(values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else float("nan")
        return cls(list(map(float, values)), float(values.mean()), float(values.std()), stderr)

    def __str__(self) -> str:
        return f"{self.mean:.1f} +- {self.stderr:.1f} (s.e., {len(self.returns)} episodes)"


def evaluate(
    model: _Agent,
    env: Optional[EnvLike] = None,
    n_episodes: int = 10,
    deterministic: bool = True,
    seed: int = 0,
) -> Evaluation:
    """Plays ``n_episodes`` episodes of ``model`` on ``env`` (default: the model's own
    environment: the instance or factory it learns on, or for a loaded model a Gymnasium
    environment of its id) and returns their mean, standard deviation and standard error. The first
    reset is seeded with ``seed``, later ones continue the environment's generator (the built-in
    Pendulum is played in Rust exactly as ``a2c eval`` plays it)."""
    n_episodes = int(n_episodes)
    if n_episodes <= 0:
        raise ValueError(f"n_episodes must be positive, not {n_episodes}")
    source = _own_source(model) if env is None else _source(env)
    if source.builtin:
        if not deterministic:
            raise ValueError("the built-in Pendulum is evaluated deterministically")
        return Evaluation.of(model._native.evaluate_builtin(n_episodes, seed))
    if source.vector is not None:
        raise TypeError("evaluate plays one environment; give an id, an env or a factory")
    instance = source.instance or source.factory()
    returns = []
    try:
        for episode in range(n_episodes):
            observation, _ = instance.reset(seed=seed if episode == 0 else None)
            total, done = 0.0, False
            while not done:
                action, _ = model.predict(observation, deterministic=deterministic)
                observation, reward, terminated, truncated, _ = instance.step(action.astype(instance.action_space.dtype))
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
    finally:
        if source.instance is None:
            instance.close()
    return Evaluation.of(returns)


def _own_source(model: _Agent) -> _Source:
    """Where the environment of ``model`` comes from: what it was given, or for a loaded model
    without one or one given a vector env, ``gymnasium.make`` of its id."""
    source = model._source
    if source.builtin or source.factory is not None or source.instance is not None:
        return source
    if source.env_id not in gym.registry and source.vector is not None:
        raise TypeError("the model learns on a vector environment; give evaluate one environment")
    if source.env_id not in gym.registry:
        raise ValueError(
            f"the model was trained on {source.env_id!r}, which is not a registered Gymnasium id; "
            "give the environment to play on (evaluate(model, env))"
        )
    return _source(source.env_id)
