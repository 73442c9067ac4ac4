"""aorl from Python: the tip/tilt adaptive-optics loop simulator, its controllers and the real-time runtime.

    import aorl
    env = aorl.TipTiltEnv(aorl.Scenario("powerlaw").set("loop.lag_frames", 2), seed=1)   # Gymnasium API
    obs, info = env.reset()
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    venv = aorl.VectorEnv("vibrations", num_envs=256, seed=1)                           # N loops in C++

Controllers (``reset()``, ``act(observation, previous_action)``): Integrator (``Integrator.optimal``), Lqg,
Predictive, TorchPolicy, RuntimePolicy, OpenLoop; ``aorl.simulate`` runs one in C++ and returns its Telemetry;
``aorl.compare`` is ``aorl compare``. ``aorl.rt.Policy`` is the C runtime; ``aorl.read_telemetry`` reads a run's
files. Errors in input raise aorl.Error (a ValueError) with the CLI's message. Units: observations and residuals in
lambda/D, commands in rad RMS.
"""

from . import _aorl, rt
from .analysis import compare
from .controllers import Controller, Integrator, Lqg, OpenLoop, Predictive, RuntimePolicy, TorchPolicy, simulate
from .envs import TipTiltEnv, VectorEnv
from .scenario import Scenario, describe_keys, preset_names
from .spaces import Box
from .telemetry import UNITS, Telemetry, read_telemetry

Error = _aorl.Error

__all__ = ["Box", "Controller", "Error", "Integrator", "Lqg", "OpenLoop", "Predictive", "RuntimePolicy", "Scenario",
           "Telemetry", "TipTiltEnv", "TorchPolicy", "UNITS", "VectorEnv", "compare", "describe_keys",
           "preset_names", "read_telemetry", "rt", "simulate"]
