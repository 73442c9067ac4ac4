"""Controllers to fly in a Python loop: reset() at an episode's start, act(observation, previous_action) per frame.

Every controller runs the C++ code the CLI runs (control/, rl/policy, rt/). The fitted ones (optimal integrator,
LQG, predictive) are fitted on their own identification run, by default on seed 1001, the one ``aorl compare``
uses for an evaluation on seed 1: evaluate on another seed than the fit.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence

from . import _aorl
from .scenario import as_scenario
from .telemetry import Telemetry

Controller = _aorl.Controller


class OpenLoop(_aorl.Controller):
    """Never moves the corrector (commands zero)."""

    def __init__(self) -> None:
        super().__init__("open_loop")


class Integrator(_aorl.Controller):
    """The integrator a_t = g c o_t - leak u_{t-1} (c = pi/2 rad RMS per lambda/D, g the dimensionless loop gain,
    u_{t-1} the sum of its previous commands). ``Integrator.optimal(scenario)`` searches the gain with the lowest RMS
    as ``aorl tune-integrator`` does; the search is in ``info``.
    """

    def __init__(self, gain: float, leak: float = 0.0) -> None:
        super().__init__("integrator", gain=float(gain), leak=float(leak))

    @classmethod
    def optimal(cls, scenario: Any, seconds: Optional[float] = None, seed: int = 1001) -> "Integrator":
        """The integrator with the gain of least residual RMS on ``scenario`` (coarse then fine scan, +-0.0005), each
        gain run for ``seconds`` (default: the CLI's, 1 s or 500 frames) on the realization of ``seed``."""
        controller = cls.__new__(cls)
        _aorl.Controller.__init__(controller, "optimal_integrator", scenario=as_scenario(scenario)._handle,
                                  seconds=seconds, seed=seed)
        return controller

    @property
    def gain(self) -> float:
        """The dimensionless loop gain g."""
        return self.info["gain"]


class Lqg(_aorl.Controller):
    """LQG (Kalman filter on an identified vibration + AR disturbance model, LQ regulator), fitted on an
    identification run of ``seconds`` (default: the CLI's, 20 s or 8192 frames) on ``seed`` with an integrator of
    loop gain ``gain`` (default: half the stability limit)."""

    def __init__(self, scenario: Any, seconds: Optional[float] = None, seed: int = 1001, gain: Optional[float] = None,
                 turbulence_order: int = 2, command_penalty: float = 1e-8) -> None:
        super().__init__("lqg", scenario=as_scenario(scenario)._handle, seconds=seconds, seed=seed, gain=gain,
                         turbulence_order=turbulence_order, command_penalty=command_penalty)


class Predictive(_aorl.Controller):
    """Data-driven linear predictive control: least-squares predictors of the pseudo-open loop, lag frames ahead,
    from its last ``history`` values (and exponential averages of time constants ``averages``, frames), fitted on an
    identification run as ``aorl simulate --controller predictive`` fits them."""

    def __init__(self, scenario: Any, seconds: Optional[float] = None, seed: int = 1001, history: int = 64,
                 startup: bool = False, averages: Sequence[float] = (), regularization: Optional[float] = None,
                 gain: Optional[float] = None) -> None:
        super().__init__("predictive", scenario=as_scenario(scenario)._handle, seconds=seconds, seed=seed,
                         history=int(history), startup=bool(startup), averages=[float(a) for a in averages],
                         regularization=regularization, gain=gain)


class TorchPolicy(_aorl.Controller):
    """A policy trained by ``aorl train`` (its folder, DIR/policy, or policy.pt) run with LibTorch, as
    ``--runtime torch``. Needs a build with LibTorch."""

    def __init__(self, path: Any) -> None:
        super().__init__("torch", path=os.fspath(path))


class RuntimePolicy(_aorl.Controller):
    """A trained policy run by the torch-free real-time runtime in float32, as ``--runtime rt``: a .aorlrt file, or a
    policy folder's policy.aorlrt (exported on the fly from policy.pt when it is missing or older). For the C API
    itself, float32 in and out, see aorl.rt.Policy."""

    def __init__(self, path: Any) -> None:
        super().__init__("runtime", path=os.fspath(path))


def simulate(scenario: Any, controller: Any, seconds: float = 10.0, seed: int = 1) -> Telemetry:
    """Runs ``controller`` in closed loop on ``scenario`` for ``seconds`` (one episode of that length) from ``seed``,
    in C++ (the loop of ``aorl simulate``); its telemetry."""
    t = _aorl.simulate(as_scenario(scenario)._handle, controller, float(seconds), int(seed))
    return Telemetry(t_s=t["t_s"], disturbance=t["disturbance"], residual=t["residual"],
                     observation=t["observation"], command=t["command"], correction=t["correction"],
                     reward=t["reward"], rate_hz=t["rate_hz"], runaway_frames=t["runaway_frames"])
