"""Shared pieces of the Python tests: the aorl CLI (for parity with the C++ runs) and a small trained policy."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
AORL = os.environ.get("AORL_BINARY", str(ROOT / "build" / "aorl"))


def run_aorl(*args, check=True):
    """Runs the aorl CLI; returns the CompletedProcess (stdout, stderr as text)."""
    result = subprocess.run([AORL, *map(str, args)], capture_output=True, text=True,
                            env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    if check and result.returncode != 0:
        raise AssertionError(f"aorl {' '.join(map(str, args))} failed ({result.returncode}):\n{result.stderr}")
    return result


def read_csv(file):
    """A CSV table written by the CLI: (column names, rows x columns array)."""
    with open(file) as f:
        header = f.readline().strip().split(",")
        return header, np.loadtxt(f, delimiter=",", ndmin=2)


def read_json(file):
    with open(file) as f:
        return json.load(f)


@pytest.fixture(scope="session")
def policy_dir(tmp_path_factory):
    """A policy folder trained for two short episodes by `aorl train` and exported (policy.pt and policy.aorlrt)."""
    if "train" not in run_aorl("--help").stdout:
        pytest.skip("this aorl is built without `aorl train` (no LibTorch)")
    out = tmp_path_factory.mktemp("policy") / "run"
    run_aorl("train", "--scenario", "vibrations", "--set", "loop.episode_length=100", "--set", "sensor.model=linear",
             "--episodes", "2", "--rdpg", "warmup_episodes=1", "--rdpg", "train_steps_per_episode=3", "--rdpg",
             "batch_size=4", "--rdpg", "eval_every=100", "--rdpg", "pretrain_steps=5", "--out", out)
    run_aorl("export", "--policy", out / "policy")
    assert (out / "policy" / "policy.aorlrt").is_file()
    return out / "policy"
