"""aorl.compare: the CLI's ``aorl compare`` run in-process, its files read back as one dict."""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Optional, Sequence

import numpy as np

from . import _aorl
from .scenario import as_scenario
from .telemetry import read_telemetry


def compare(scenario: Any, seconds: float = 10.0, seed: int = 1, *, id_seed: Optional[int] = None,
            tune_seconds: Optional[float] = None, id_seconds: Optional[float] = None, history: int = 64,
            averages: Sequence[float] = (), startup: bool = False, regularization: Optional[float] = None,
            turbulence_order: int = 2, settle_seconds: Optional[float] = None, policy: Any = None,
            runtime: str = "torch", out: Any = None) -> dict:
    """Open loop, the optimal integrator, LQG, predictive control (an RL policy with ``policy``) and the bound on
    one realization, exactly as ``aorl compare`` (the same code, in-process; the options are its own).

    Returns summary.json's content (``result["integrator"]["rms"]``, ``result["lqg"]["rms"]``, ... lambda/D, and
    "units") with three more keys: "psd" (psd.csv: frequency_hz and one (lambda/D)^2/Hz column per controller, x + y),
    "table" (table.md) and "telemetry" (each controller's aorl.Telemetry). The files are written to ``out`` when
    given (then also the figures' inputs), else to a temporary folder that is removed.
    """
    scenario = as_scenario(scenario)
    with tempfile.TemporaryDirectory(prefix="aorl-compare-") as tmp:
        scenario_file = os.path.join(tmp, "scenario.toml")
        with open(scenario_file, "w") as f:
            f.write(scenario.to_toml())
        folder = os.fspath(out) if out is not None else os.path.join(tmp, "out")
        args = ["compare", "--scenario", scenario_file, "--seconds", repr(float(seconds)), "--seed", str(int(seed)),
                "--history", str(int(history)), "--turbulence-order", str(int(turbulence_order)), "--no-report",
                "--out", folder]
        optional = {"--id-seed": id_seed, "--tune-seconds": tune_seconds, "--id-seconds": id_seconds,
                    "--regularization": regularization, "--settle-seconds": settle_seconds}
        for flag, value in optional.items():
            if value is not None:
                args += [flag, repr(value) if isinstance(value, float) else str(value)]
        if startup:
            args.append("--startup")
        for a in averages:
            args += ["--averages", repr(float(a))]
        if policy is not None:
            args += ["--policy", os.fspath(policy), "--runtime", runtime]
        _aorl.run_compare(args)
        with open(os.path.join(folder, "summary.json")) as f:
            result = json.load(f)
        with open(os.path.join(folder, "psd.csv")) as f:
            header = f.readline().strip().split(",")
            table = np.loadtxt(f, delimiter=",", ndmin=2)
        result["psd"] = {name: table[:, k].copy() for k, name in enumerate(header)}
        with open(os.path.join(folder, "table.md")) as f:
            result["table"] = f.read()
        result["telemetry"] = {key: read_telemetry(folder, "telemetry_" + key)
                               for key in ("open_loop", "integrator", "lqg", "predictive", "rl")
                               if os.path.isfile(os.path.join(folder, f"telemetry_{key}.fits"))}
    return result
