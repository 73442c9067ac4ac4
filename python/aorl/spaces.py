"""Gymnasium spaces: gymnasium.spaces.Box when gymnasium is importable, else a Box with the same attributes."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

try:  # pragma: no cover - depends on the installation
    import gymnasium as _gymnasium
except ImportError:  # pragma: no cover
    _gymnasium = None


class Box:
    """A box in R^n (the subset of gymnasium.spaces.Box that the aorl environments use).

    ``shape``, ``low``, ``high`` and ``dtype`` as Gymnasium's; ``contains(x)`` (``x in box``) tells whether ``x`` is an
    array of that shape, of a dtype that casts safely to ``dtype``, within the bounds (NaN is not); ``sample()`` draws
    from ``seed()``'s generator (uniform on bounded components, normal on unbounded ones).
    """

    def __init__(self, low: Any, high: Any, shape: Sequence[int], dtype: Any = np.float64, seed: Optional[int] = None):
        self.dtype = np.dtype(dtype)
        self.shape = tuple(int(n) for n in shape)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()
        if np.any(self.low > self.high):
            raise ValueError(f"Box: low {self.low} above high {self.high}")
        self._np_random = np.random.default_rng(seed)

    def seed(self, seed: Optional[int] = None) -> list:
        self._np_random = np.random.default_rng(seed)
        return [seed]

    @property
    def np_random(self) -> np.random.Generator:
        return self._np_random

    def is_bounded(self, manner: str = "both") -> bool:
        below, above = bool(np.all(np.isfinite(self.low))), bool(np.all(np.isfinite(self.high)))
        return {"both": below and above, "below": below, "above": above}[manner]

    def contains(self, x: Any) -> bool:
        if not isinstance(x, np.ndarray):
            try:
                x = np.asarray(x, dtype=self.dtype)
            except (ValueError, TypeError):
                return False
        return bool(np.can_cast(x.dtype, self.dtype) and x.shape == self.shape
                    and np.all(x >= self.low) and np.all(x <= self.high))

    def __contains__(self, x: Any) -> bool:
        return self.contains(x)

    def sample(self) -> np.ndarray:
        bounded = np.isfinite(self.low) & np.isfinite(self.high)
        out = self._np_random.normal(size=self.shape)
        uniform = self._np_random.uniform(np.where(bounded, self.low, 0.0), np.where(bounded, self.high, 1.0))
        out = np.where(bounded, uniform, out)
        below = np.isfinite(self.low) & ~bounded
        above = np.isfinite(self.high) & ~bounded
        out = np.where(below, self.low + self._np_random.exponential(size=self.shape), out)
        out = np.where(above, self.high - self._np_random.exponential(size=self.shape), out)
        return out.astype(self.dtype)

    def __eq__(self, other: Any) -> bool:
        return (isinstance(other, Box) and self.shape == other.shape and self.dtype == other.dtype
                and np.array_equal(self.low, other.low) and np.array_equal(self.high, other.high))

    def __repr__(self) -> str:
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"


def box(low: float, high: float, shape: Sequence[int]) -> Any:
    """A float64 box: gymnasium.spaces.Box when gymnasium is importable, else aorl.spaces.Box."""
    if _gymnasium is not None:
        return _gymnasium.spaces.Box(low=low, high=high, shape=tuple(shape), dtype=np.float64)
    return Box(low, high, shape, np.float64)


def have_gymnasium() -> bool:
    return _gymnasium is not None
