"""Telemetry of a run: the files ``aorl simulate`` / ``compare`` / ``evaluate`` write, as numpy arrays with units."""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Optional

import numpy as np

from . import _aorl

#: The unit of each field of Telemetry.
UNITS = {"t_s": "s", "disturbance": "lambda/D", "residual": "lambda/D", "observation": "lambda/D",
         "command": "rad RMS", "correction": "rad RMS", "reward": "dimensionless"}

# Telemetry fields and the file columns (x, y) they come from.
_COLUMNS = {"disturbance": ("dist_x", "dist_y"), "residual": ("res_x", "res_y"), "observation": ("obs_x", "obs_y"),
            "command": ("cmd_x", "cmd_y"), "correction": ("dm_x", "dm_y")}


@dataclasses.dataclass
class Telemetry:
    """Frame-by-frame record of a closed-loop run; row t is frame t, columns x and y. Units in ``UNITS``:

    t_s (s), disturbance d_t, residual r_t = d_t - DM_t / c (true, noise-free), observation o_t (lambda/D); command
    a_t computed at frame t after clipping, correction DM_t (rad RMS); reward r_t.
    """

    t_s: np.ndarray
    disturbance: np.ndarray
    residual: np.ndarray
    observation: np.ndarray
    command: np.ndarray
    correction: np.ndarray
    reward: np.ndarray
    rate_hz: float
    runaway_frames: Optional[int] = None

    units = UNITS

    @property
    def frames(self) -> int:
        return int(self.residual.shape[0])

    def rms(self, field: str = "residual", skip_frames: int = 0) -> dict:
        """RMS about zero of a field, lambda/D: {"rms": sqrt(<x^2 + y^2>), "rms_x", "rms_y"} (summary.json's)."""
        series = getattr(self, field)[skip_frames:]
        per_axis = np.sqrt(np.mean(series**2, axis=0))
        return {"rms": float(np.sqrt(np.mean(np.sum(series**2, axis=1)))), "rms_x": float(per_axis[0]),
                "rms_y": float(per_axis[1])}


def read_telemetry(path: Any, stem: str = "telemetry") -> Telemetry:
    """Reads a telemetry file (FITS or CSV, columns t_s, dist_x/y, res_x/y, obs_x/y, cmd_x/y, dm_x/y, reward) or the
    ``stem`` telemetry of a run folder (its .fits, else its .csv). Raises aorl.Error naming the file for a missing or
    malformed one."""
    path = os.fspath(path)
    if os.path.isdir(path):
        candidates = [os.path.join(path, stem + ext) for ext in (".fits", ".csv")]
        found = [c for c in candidates if os.path.isfile(c)]
        if not found:
            raise _aorl.Error(f"{path}: no {stem}.fits or {stem}.csv there")
        path = found[0]
    columns, data = _aorl.read_table(path)
    index = {name: k for k, name in enumerate(columns)}
    missing = [c for c in ["t_s", "reward"] + [c for pair in _COLUMNS.values() for c in pair] if c not in index]
    if missing:
        raise _aorl.Error(f"{path}: not a telemetry table, no column {', '.join(missing)}")
    fields = {name: data[:, [index[x], index[y]]].copy() for name, (x, y) in _COLUMNS.items()}
    t_s = data[:, index["t_s"]].copy()
    rate_hz = float(1.0 / (t_s[1] - t_s[0])) if t_s.size > 1 else float("nan")
    return Telemetry(t_s=t_s, reward=data[:, index["reward"]].copy(), rate_hz=rate_hz, **fields)
