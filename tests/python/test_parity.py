"""Python and C++ give the same episodes for one seed: a Python loop over TipTiltEnv against the telemetry of an
`aorl simulate` run (bit for bit, CSV written with 17 digits), VectorEnv against TipTiltEnv, aorl.simulate against
the CLI."""

import numpy as np
import pytest

import aorl
from conftest import read_csv, run_aorl

# (preset, --set overrides): optics with noise, the linear sensor, a jittering lag with a stroke limit.
CASES = [
    ("vibrations", {"sensor.noise_rms": 0.02}),
    ("powerlaw", {"sensor.model": "linear", "sensor.noise_rms": 0.01}),
    ("powerlaw", {"loop.lag_jitter_frames": 2, "loop.stroke_limit_rad": 0.5}),
]
COLUMNS = {"disturbance": ("dist_x", "dist_y"), "residual": ("res_x", "res_y"), "observation": ("obs_x", "obs_y"),
           "command": ("cmd_x", "cmd_y"), "correction": ("dm_x", "dm_y")}


def cli_telemetry(tmp_path, preset, keys, seconds, seed, *controller):
    sets = [a for k, v in keys.items() for a in ("--set", f"{k}={v}")]
    run_aorl("simulate", "--scenario", preset, *sets, "--seconds", seconds, "--seed", seed, *controller,
             "--out", tmp_path / "run")
    header, data = read_csv(tmp_path / "run" / "telemetry.csv")
    return {name: data[:, [header.index(x), header.index(y)]] for name, (x, y) in COLUMNS.items()} | {
        "reward": data[:, header.index("reward")]}


def python_loop(scenario, controller, frames, seed):
    """The loop of control::run_closed_loop, in Python: record frame k, act on it, step."""
    env = aorl.TipTiltEnv(scenario)
    obs, _ = env.reset(seed=seed)
    controller.reset()
    rows = {k: [] for k in ("disturbance", "residual", "observation", "command", "correction", "reward")}
    reward = env.reward
    for k in range(frames):
        rows["observation"].append(obs)
        rows["residual"].append(env.residual)
        rows["disturbance"].append(env.disturbance)
        rows["correction"].append(env.correction)
        rows["reward"].append(reward)
        action = controller.act(obs, env.applied)
        obs, reward, terminated, truncated, info = env.step(action)
        rows["command"].append(env.applied)
        assert truncated == (k == frames - 1) and not terminated
    return {k: np.array(v) for k, v in rows.items()}


@pytest.mark.parametrize("preset,keys", CASES)
def test_python_episode_equals_aorl_simulate(tmp_path, preset, keys):
    frames, seed, gain = 400, 7, 0.35
    cpp = cli_telemetry(tmp_path, preset, keys, frames / 1000, seed, "--controller", "integrator", "--gain", gain)
    scenario = aorl.Scenario(preset, keys).set("loop.episode_length", frames)
    py = python_loop(scenario, aorl.Integrator(gain), frames, seed)
    for name in cpp:
        np.testing.assert_array_equal(py[name], cpp[name], err_msg=name)
    assert np.abs(cpp["residual"]).max() > 0.01  # the loop moved


def test_aorl_simulate_function_equals_cli_and_reads_back(tmp_path):
    keys = {"sensor.noise_rms": 0.02}
    cpp = cli_telemetry(tmp_path, "vibrations", keys, 0.3, 11, "--controller", "integrator", "--gain", 0.4)
    t = aorl.simulate(aorl.Scenario("vibrations", keys), aorl.Integrator(0.4), seconds=0.3, seed=11)
    for name in cpp:
        np.testing.assert_array_equal(getattr(t, name), cpp[name], err_msg=name)
    # The run folder's telemetry through aorl.read_telemetry: FITS (the folder's default) and CSV give the same.
    fits = aorl.read_telemetry(tmp_path / "run")
    csv = aorl.read_telemetry(tmp_path / "run" / "telemetry.csv")
    for name in cpp:
        np.testing.assert_array_equal(getattr(fits, name), cpp[name], err_msg=name)
        np.testing.assert_array_equal(getattr(csv, name), cpp[name], err_msg=name)
    assert fits.rate_hz == pytest.approx(1000.0) and fits.frames == 300 and fits.units["command"] == "rad RMS"
    summary = __import__("json").load(open(tmp_path / "run" / "summary.json"))
    assert fits.rms()["rms"] == pytest.approx(summary["rms"], rel=1e-12)


@pytest.mark.parametrize("sensor", ["optics", "linear"])
def test_vector_env_equals_single_envs_across_autoreset(sensor):
    n, length, steps, base = 4, 25, 60, 100
    scenario = aorl.Scenario("powerlaw", {"sensor.model": sensor, "sensor.noise_rms": 0.02,
                                          "loop.episode_length": length})
    actions = np.random.default_rng(3).uniform(-0.2, 0.2, size=(steps, n, 2))
    venv = aorl.VectorEnv(scenario, n, seed=base)
    obs, info = venv.reset()
    record = [obs]
    truncations, rewards = [], []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        record.append(obs)
        truncations.append(trunc)
        rewards.append(r)
        assert not term.any()
    record, truncations, rewards = np.array(record), np.array(truncations), np.array(rewards)
    for i in range(n):
        env = aorl.TipTiltEnv(scenario)
        episode, needs_reset = 0, True
        for t in range(steps + 1):
            if needs_reset:  # next-step autoreset: this step (or the first reset) starts the next episode
                expected, _ = env.reset(seed=base + i + episode * n)
                episode += 1
                needs_reset = False
                if t > 0:
                    assert rewards[t - 1, i] == 0.0 and not truncations[t - 1, i]
            else:
                expected, reward, _, truncated, _ = env.step(actions[t - 1, i])
                assert rewards[t - 1, i] == reward and truncations[t - 1, i] == truncated
                needs_reset = truncated
            np.testing.assert_array_equal(record[t, i], expected)
    assert truncations[length - 1].all() and truncations.sum() == n * 2


def test_vector_env_reset_seeds_and_next_episodes():
    venv = aorl.VectorEnv(aorl.Scenario("vibrations").set("sensor.model", "linear"), 3)
    venv.reset(seed=10)
    np.testing.assert_array_equal(venv.episode_seeds, [10, 11, 12])
    venv.reset()
    np.testing.assert_array_equal(venv.episode_seeds, [13, 14, 15])
    single = aorl.TipTiltEnv(aorl.Scenario("vibrations").set("sensor.model", "linear"))
    single.reset(seed=14)
    np.testing.assert_array_equal(venv.residuals[1], single.residual)
