"""Scenarios: a preset or a TOML file, with overrides, exactly as the CLI's --scenario and --set."""

from __future__ import annotations

import json
import math
import os
import tomllib
from typing import Any, Iterable, Mapping, Union

import numpy as np

from . import _aorl

Error = _aorl.Error


def _toml_value(value: Any) -> str:
    """A Python value as a TOML literal (the value side of a --set override)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(value, (str, os.PathLike)):
        return json.dumps(os.fspath(value))  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"scenario value {value!r}: expected a bool, number, string, list or dict, got "
                    f"{type(value).__name__}")


class Scenario:
    """A closed-loop experiment: loop timing, optics, disturbances, sensor, reward.

    ``Scenario("powerlaw")`` loads an embedded preset (``aorl.preset_names()``), ``Scenario("my.toml")`` a TOML file
    (every key: ``aorl.describe_keys()`` or docs/configuration.md). ``set("loop.lag_frames", 2)`` overrides one key as
    ``--set loop.lag_frames=2`` does (array elements by index: ``"disturbance.vibration.0.amplitude"``) and returns
    the scenario. An unknown key, a wrong type or an out-of-range value raises :class:`aorl.Error` (a ValueError)
    with the CLI's message, naming the file, the key and the value; the scenario is then left as it was.

    Environments and controllers copy the scenario when they are built: a later ``set`` does not change them.
    """

    def __init__(self, source: Union[str, os.PathLike] = "vibrations",
                 overrides: Union[Mapping[str, Any], Iterable[str], None] = None):
        self._handle = _aorl.load_scenario(os.fspath(source), [])
        if isinstance(overrides, Mapping):
            for key, value in overrides.items():
                self.set(key, value)
        elif overrides is not None:
            for assignment in overrides:
                self._handle = self._handle.with_override(str(assignment))

    @classmethod
    def from_toml(cls, text: str, base_dir: Union[str, os.PathLike] = ".", source: str = "<toml text>") -> "Scenario":
        """A scenario from TOML text; relative file paths in it resolve against ``base_dir``."""
        scenario = cls.__new__(cls)
        scenario._handle = _aorl.parse_scenario(text, source, os.fspath(os.path.abspath(base_dir)), [])
        return scenario

    def set(self, key: str, value: Any) -> "Scenario":
        """Overrides ``key`` (dotted, e.g. "sensor.noise_rms") with ``value``; returns this scenario."""
        self._handle = self._handle.with_override(f"{key}={_toml_value(value)}")
        return self

    def get(self, key: str) -> Any:
        """The value of a dotted key of the resolved scenario (e.g. "loop.rate_hz"), as TOML gives it."""
        node: Any = self.to_dict()
        for part in key.split("."):
            if isinstance(node, list) and part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            elif isinstance(node, dict) and part in node:
                node = node[part]
            else:
                raise KeyError(f"scenario {self.name}: no key {key!r}")
        return node

    def to_toml(self) -> str:
        """The fully resolved scenario as TOML (every key), loadable by Scenario.from_toml and the CLI."""
        return self._handle.to_toml()

    def to_dict(self) -> dict:
        """The fully resolved scenario as nested dicts."""
        return tomllib.loads(self.to_toml())

    def copy(self) -> "Scenario":
        scenario = Scenario.__new__(Scenario)
        scenario._handle = self._handle.__copy__()
        return scenario

    @property
    def name(self) -> str:
        return self._handle.name

    @property
    def description(self) -> str:
        return self._handle.description

    @property
    def overrides(self) -> list:
        """The overrides applied so far, "dotted.key=value" (TOML values), in order."""
        return list(self._handle.overrides)

    @property
    def rate_hz(self) -> float:
        """Loop rate, Hz."""
        return self._handle.rate_hz

    @property
    def lag_frames(self) -> int:
        """Servo lag, frames."""
        return self._handle.lag_frames

    @property
    def episode_length(self) -> int:
        """Frames per episode."""
        return self._handle.episode_length

    @property
    def sensor_model(self) -> str:
        """"optics" (focal image + centre of gravity) or "linear"."""
        return self._handle.sensor_model

    def __repr__(self) -> str:
        extra = f", overrides={self.overrides!r}" if self.overrides else ""
        return f"Scenario({self.name!r}{extra})"


def as_scenario(scenario: Union[Scenario, str, os.PathLike]) -> Scenario:
    """``scenario`` itself, or the Scenario of a preset name or TOML file."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, os.PathLike)):
        return Scenario(scenario)
    raise TypeError(f"scenario: expected an aorl.Scenario, a preset name or a TOML file, got {type(scenario).__name__}")


def preset_names() -> list:
    """Names of the embedded presets."""
    return list(_aorl.preset_names())


def describe_keys() -> str:
    """Every scenario key with its default and documentation, one per line."""
    return _aorl.describe_keys()
