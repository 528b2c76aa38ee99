"""Type stubs of the compiled module ``a2c._native`` (python/src/): the agent that
``a2c.A2C`` and ``a2c.PPO`` hold. Use those classes; this module is their engine."""

from typing import Any, Callable, Optional, Sequence

import numpy as np

__version__: str

def setting_names() -> list[str]:
    """The names of every config key of the agents the package trains (continuous control)."""

class Agent:
    """A config, the Gaussian MLP actor-critic, and what its last ``learn`` recorded."""

    def __init__(
        self,
        preset: str,
        settings: Sequence[tuple[str, Any]],
        env_id: str,
        observation_size: Optional[int] = None,
        action_low: Optional[Sequence[float]] = None,
        action_high: Optional[Sequence[float]] = None,
    ) -> None: ...
    def learn(
        self,
        total_timesteps: int,
        envs: Any = None,
        make_eval_env: Optional[Callable[[], Any]] = None,
        progress_bar: bool = True,
        continue_run: bool = False,
        should_stop: Optional[Callable[[], bool]] = None,
        live: bool = False,
        tensorboard: Optional[str] = None,
    ) -> None:
        """Trains for ``total_timesteps`` more steps (see ``a2c.PPO.learn``)."""
    def predict(self, observations: np.ndarray, deterministic: bool) -> np.ndarray:
        """Actions in [-1, 1], one row per row of ``observations``."""
    def evaluate_builtin(self, episodes: int, seed: int) -> list[float]:
        """Returns of deterministic episodes on the built-in Pendulum."""
    def save(self, dir: str, overwrite: bool = False) -> None:
        """Writes the run folder ``dir``."""
    @staticmethod
    def load(dir: str) -> "Agent":
        """The agent of the run folder ``dir``."""
    def parameters(self) -> dict[str, np.ndarray]:
        """The network's weights by name."""
    def set_parameters(self, parameters: dict[str, Any], exact: bool) -> None:
        """Sets the network's weights by name."""
    def export_onnx(self, path: str) -> None:
        """Writes the deterministic policy as ONNX."""
    @property
    def config_toml(self) -> str: ...
    @property
    def algorithm(self) -> str: ...
    @property
    def n_envs(self) -> int: ...
    @property
    def n_steps(self) -> int: ...
    @property
    def eval_every_steps(self) -> int: ...
    @property
    def env_id(self) -> str: ...
    @property
    def action_bounds(self) -> tuple[list[float], list[float]]: ...
    @property
    def num_timesteps(self) -> int: ...
    @property
    def episodes(self) -> list[tuple[int, float]]: ...
    @property
    def evaluations(self) -> list[tuple[int, float, Optional[float]]]: ...

class Bridge:
    """A ``gymnasium.vector`` environment as the learners see it (for tests)."""

    def __init__(self, envs: Any) -> None: ...
    def reset(self, seed: int) -> list[float]: ...
    def step(self, actions: Sequence[float]) -> Any: ...
