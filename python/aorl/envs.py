"""The tip/tilt loop with the Gymnasium API: one environment (TipTiltEnv) and N stepped in C++ (VectorEnv)."""

from __future__ import annotations

import operator
from typing import Any, Optional, Tuple

import numpy as np

from . import _aorl
from .scenario import Scenario, as_scenario
from .spaces import _gymnasium, box

_SEED_LIMIT = 2**64


def _check_seed(seed: Any) -> int:
    try:
        value = operator.index(seed)
    except TypeError:
        raise TypeError(f"seed {seed!r}: expected a non-negative integer, got {type(seed).__name__}") from None
    if not 0 <= value < _SEED_LIMIT:
        raise ValueError(f"seed {value}: must be in [0, 2**64)")
    return value


def _seeding_rng(seed: Optional[int]) -> np.random.Generator:
    # gymnasium.utils.seeding.np_random's generator.
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))


if _gymnasium is not None:
    _EnvBase: Any = _gymnasium.Env
    _VectorBase: Any = _gymnasium.vector.VectorEnv
    _NEXT_STEP: Any = getattr(getattr(_gymnasium.vector, "AutoresetMode", None), "NEXT_STEP", "NextStep")
else:
    class _EnvBase:
        """gymnasium.Env's seeding and bookkeeping, for when gymnasium is not installed."""

        metadata: dict = {"render_modes": []}
        render_mode = None
        spec = None
        _np_random: Optional[np.random.Generator] = None

        @property
        def np_random(self) -> np.random.Generator:
            if self._np_random is None:
                self._np_random = _seeding_rng(None)
            return self._np_random

        @property
        def unwrapped(self) -> Any:
            return self

        def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None) -> Any:
            if seed is not None:
                self._np_random = _seeding_rng(seed)

        def render(self) -> None:
            return None

        def close(self) -> None:
            pass

        def __enter__(self) -> Any:
            return self

        def __exit__(self, *args: Any) -> bool:
            self.close()
            return False

    _VectorBase = _EnvBase
    _NEXT_STEP = "NextStep"


def _no_options(options: Optional[dict]) -> None:
    if options:
        raise ValueError(f"reset options {sorted(options)}: the aorl environments take none (set scenario keys with "
                         "aorl.Scenario.set)")


class TipTiltEnv(_EnvBase):
    """The closed tip/tilt loop of a scenario with the Gymnasium API (gymnasium.Env when gymnasium is installed).

    One frame, tau = lag_frames (docs/loop.md): the action a_t (incremental tip/tilt command, rad RMS, clipped to
    +-action_limit) reaches the corrector tau frames later; the observation is the centre of gravity of the focal
    image (lambda/D, with the scenario's sensor noise), or the residual itself for the linear sensor; the reward is
    -|o|^2 / b^2.

    - ``reset(seed=None, options=None) -> (observation, info)``: observation float64 (2,), info {"runaway",
      "episode_seed"}.
    - ``step(action) -> (observation, reward, terminated, truncated, info)``: ``action`` of shape (2,), any real
      dtype (converted to float64); the episode is truncated after ``episode_length`` frames (loop.episode_length),
      never terminated; ``info["runaway"]`` flags the stroke limit hit or the residual out of the sensor's range.
      A wrong shape or dtype, a NaN or infinite action, a step before reset or after the episode's end raise
      (ValueError, TypeError, RuntimeError); the environment is then unchanged.
    - ``observation_space``: Box(-inf, inf, (2,), float64); ``action_space``: Box(-limit, limit, (2,), float64).

    Seeds: ``reset(seed=s)`` starts the episode of seed s; each later ``reset()`` the next seed, s + 1, s + 2, ...
    (the episodes ``aorl simulate --seed s`` runs, bit for bit). ``TipTiltEnv(scenario, seed=s)`` makes s the seed of
    the first ``reset()``; without any seed the first one is drawn from ``np_random``.

    For analysis, the current frame's ``residual``, ``disturbance`` (lambda/D), ``correction`` and ``applied`` (the
    last action after clipping, rad RMS: the previous action to hand a controller) and ``frame``.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario: Any = "vibrations", seed: Optional[int] = None, render_mode: Optional[str] = None):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: TipTiltEnv does not render (telemetry: aorl.simulate)")
        self.render_mode = None
        self.scenario: Scenario = as_scenario(scenario).copy()
        self._core = _aorl.TipTiltEnvCore(self.scenario._handle)
        limit = self._core.action_limit
        self.action_space = box(-limit, limit, (2,))
        self.observation_space = box(-np.inf, np.inf, (2,))
        self._base_seed = None if seed is None else _check_seed(seed)
        self._episode = 0

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None) -> Tuple[np.ndarray, dict]:
        _no_options(options)
        if seed is not None:
            seed = _check_seed(seed)
        super().reset(seed=seed)
        if seed is not None:
            self._base_seed, self._episode = seed, 0
        elif self._base_seed is None:
            self._base_seed, self._episode = int(self.np_random.integers(0, 2**63)), 0
        elif self._core.started:
            self._episode += 1
        episode_seed = (self._base_seed + self._episode) % _SEED_LIMIT
        observation = self._core.reset(episode_seed)
        return observation, {"runaway": self._core.runaway, "episode_seed": episode_seed}

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, dict]:
        return self._core.step(action)

    @property
    def frame(self) -> int:
        """The frame index within the episode (0 after reset)."""
        return self._core.frame

    @property
    def reward(self) -> float:
        """The reward of the current frame (what the last step returned; o_0's after reset)."""
        return self._core.reward

    @property
    def residual(self) -> np.ndarray:
        """True residual r_t = d_t - DM_t / c of the current frame, lambda/D."""
        return self._core.residual

    @property
    def disturbance(self) -> np.ndarray:
        """Disturbance d_t of the current frame, lambda/D."""
        return self._core.disturbance

    @property
    def correction(self) -> np.ndarray:
        """Corrector position DM_t of the current frame, rad RMS."""
        return self._core.correction

    @property
    def applied(self) -> np.ndarray:
        """The last action after clipping, rad RMS (zero after reset): the previous action of a controller."""
        return self._core.applied

    @property
    def episode_length(self) -> int:
        """Frames per episode (truncation)."""
        return self._core.episode_length

    @property
    def rate_hz(self) -> float:
        """Loop rate, Hz."""
        return self._core.rate_hz

    @property
    def action_limit(self) -> float:
        """Each action component is clipped to +-this, rad RMS."""
        return self._core.action_limit

    def __repr__(self) -> str:
        return f"TipTiltEnv({self.scenario!r})"


class VectorEnv(_VectorBase):
    """N tip/tilt loops stepped in C++ in one call, with Gymnasium's vector API (gymnasium.vector.VectorEnv when
    gymnasium is installed).

    - ``reset(seed=None, options=None) -> (observations (N, 2), info)``
    - ``step(actions (N, 2)) -> (observations (N, 2), rewards (N,), terminated (N,), truncated (N,), info)``, float64
      and bool arrays; ``info["runaway"]`` (N,) with its mask ``info["_runaway"]``. The GIL is released while the
      environments step (one thread).

    Autoreset: next-step mode (gymnasium.vector.AutoresetMode.NEXT_STEP, Gymnasium's default): after the step that
    truncates environment i, the next ``step`` resets it instead of stepping it (its action is ignored) and returns
    its first observation with reward 0, terminated and truncated False.

    Seeds: environment i runs the episodes of seeds s + i, s + i + N, s + i + 2N, ... (s = ``reset(seed=s)``'s, or
    the constructor's for the first ``reset()``, else drawn from ``np_random``); ``reset(seed=[s_0, ..., s_N-1])``
    gives each its own, s_i, s_i + N, ... (equal seeds: the same realization, e.g. for antithetic search); a later
    ``reset()`` starts every environment's next episode. With N = 1 this is TipTiltEnv's sequence.
    ``episode_seeds`` gives the current ones.
    Bad actions (shape, dtype, NaN) raise before any environment moves.
    """

    metadata = {"render_modes": [], "autoreset_mode": _NEXT_STEP}

    def __init__(self, scenario: Any = "vibrations", num_envs: int = 1, seed: Optional[int] = None):
        num_envs = operator.index(num_envs)
        if num_envs < 1:
            raise ValueError(f"num_envs = {num_envs}: must be at least 1")
        self.render_mode = None
        self.scenario: Scenario = as_scenario(scenario).copy()
        self._core = _aorl.VectorEnvCore(self.scenario._handle, num_envs)
        self.num_envs = num_envs
        limit = self.scenario._handle.action_limit_rad
        self.single_action_space = box(-limit, limit, (2,))
        self.single_observation_space = box(-np.inf, np.inf, (2,))
        self.action_space = box(-limit, limit, (num_envs, 2))
        self.observation_space = box(-np.inf, np.inf, (num_envs, 2))
        self._base_seed = None if seed is None else _check_seed(seed)
        self._started = False

    @property
    def np_random(self) -> np.random.Generator:
        if getattr(self, "_np_random", None) is None:
            self._np_random = _seeding_rng(None)
        return self._np_random

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None) -> Tuple[np.ndarray, dict]:
        _no_options(options)
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [_check_seed(s) for s in seed]
            self._np_random = _seeding_rng(seeds[0] if seeds else None)
            observations = self._core.reset_seeds(seeds)
        elif seed is not None:
            seed = _check_seed(seed)
            self._np_random = _seeding_rng(seed)
            observations = self._core.reset(seed)
        elif not self._started:
            base = self._base_seed if self._base_seed is not None else int(self.np_random.integers(0, 2**63))
            observations = self._core.reset(base)
        else:
            observations = self._core.reset_next()
        self._started = True
        seeds = np.array(self._core.episode_seeds, dtype=np.uint64)
        return observations, {"episode_seed": seeds, "_episode_seed": np.ones(self.num_envs, dtype=bool)}

    def step(self, actions: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        return self._core.step(actions)

    @property
    def episode_seeds(self) -> np.ndarray:
        """The seed of each environment's current episode."""
        return np.array(self._core.episode_seeds, dtype=np.uint64)

    @property
    def residuals(self) -> np.ndarray:
        """True residuals of the current frames, (N, 2), lambda/D."""
        return self._core.residuals()

    def close(self, **kwargs: Any) -> None:
        pass

    def __repr__(self) -> str:
        return f"VectorEnv({self.scenario!r}, num_envs={self.num_envs})"
