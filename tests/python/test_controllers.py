"""Controllers flown from Python match the CLI's runs, the runtime's C API matches its controller, and
aorl.compare returns what `aorl compare` writes."""

import numpy as np
import pytest

import aorl
from conftest import read_csv, read_json, run_aorl
from test_parity import cli_telemetry, python_loop

LINEAR = {"sensor.model": "linear", "sensor.noise_rms": 0.01}


def test_optimal_integrator_is_the_cli_gain_search(tmp_path):
    scenario = aorl.Scenario("vibrations", LINEAR)
    integrator = aorl.Integrator.optimal(scenario, seconds=0.5, seed=5)
    sets = [a for k, v in LINEAR.items() for a in ("--set", f"{k}={v}")]
    run_aorl("tune-integrator", "--scenario", "vibrations", *sets,
             "--seconds", 0.5, "--seed", 5, "--out", tmp_path)
    cli = read_json(tmp_path / "summary.json")
    assert integrator.gain == cli["gain"]
    search = integrator.info
    assert search["rms"] == min(search["rms_values"]) and len(search["gains"]) == len(search["rms_values"])
    # The optimum beats gains either side of it on the realization it was tuned on.
    for gain in (integrator.gain * 0.5, min(integrator.gain * 1.5, 0.6)):
        assert aorl.simulate(scenario, aorl.Integrator(gain), 0.5, 5).rms()["rms"] > search["rms"]


@pytest.mark.parametrize("kind", ["lqg", "predictive"])
def test_fitted_controllers_fly_as_in_the_cli(tmp_path, kind):
    # `aorl simulate --controller K --seed 1` fits on seed 1001 with the CLI's defaults, as aorl.Lqg / Predictive do.
    frames = 500
    cpp = cli_telemetry(tmp_path, "vibrations", LINEAR, frames / 1000, 1, "--controller", kind, "--history", 16)
    scenario = aorl.Scenario("vibrations", LINEAR).set("loop.episode_length", frames)
    controller = aorl.Lqg(scenario) if kind == "lqg" else aorl.Predictive(scenario, history=16)
    assert controller.name == kind and controller.info["seed"] == 1001
    py = python_loop(scenario, controller, frames, 1)
    for name in cpp:
        np.testing.assert_array_equal(py[name], cpp[name], err_msg=name)


def test_lqg_and_predictive_beat_the_integrator_on_vibrations():
    # The physics the peer controllers exist for: vibrations are predictable, an integrator lags them.
    scenario = aorl.Scenario("vibrations", LINEAR)
    integrator = aorl.simulate(scenario, aorl.Integrator.optimal(scenario, seed=1001), 2.0, 1).rms(skip_frames=500)
    lqg = aorl.simulate(scenario, aorl.Lqg(scenario), 2.0, 1).rms(skip_frames=500)
    predictive = aorl.simulate(scenario, aorl.Predictive(scenario, history=32), 2.0, 1).rms(skip_frames=500)
    open_loop = aorl.simulate(scenario, aorl.OpenLoop(), 2.0, 1).rms(skip_frames=500)
    assert lqg["rms"] < 0.8 * integrator["rms"] and predictive["rms"] < 0.8 * integrator["rms"]
    assert integrator["rms"] < open_loop["rms"]


def test_act_without_previous_action_uses_its_own_last_command():
    # An integrator's command depends on a_{t-1} only through its own sum, a leaky one on u_{t-1}: without
    # previous_action it takes its own last command, which is what a loop without clipping applies.
    a, b = aorl.Integrator(0.3, leak=0.01), aorl.Integrator(0.3, leak=0.01)
    rng = np.random.default_rng(2)
    previous = np.zeros(2)
    for _ in range(20):
        o = rng.normal(size=2)
        previous = b.act(o, previous)
        np.testing.assert_array_equal(a.act(o), previous)
    a.reset()
    np.testing.assert_allclose(a.act(np.array([0.1, 0.0])), [0.3 * np.pi / 2 * 0.1, 0.0], rtol=1e-15)


@pytest.mark.parametrize("runtime", ["rt", "torch"])
def test_learned_policies_fly_as_in_the_cli(tmp_path, policy_dir, runtime):
    frames = 300
    cpp = cli_telemetry(tmp_path, "vibrations", LINEAR, frames / 1000, 3, "--controller", "rl", "--runtime", runtime,
                        "--policy", policy_dir)
    scenario = aorl.Scenario("vibrations", LINEAR).set("loop.episode_length", frames)
    controller = aorl.RuntimePolicy(policy_dir) if runtime == "rt" else aorl.TorchPolicy(policy_dir)
    assert controller.info["runtime"] == runtime
    py = python_loop(scenario, controller, frames, 3)
    for name in cpp:
        np.testing.assert_array_equal(py[name], cpp[name], err_msg=name)


def test_rt_c_api_matches_the_runtime_controller(policy_dir):
    policy = aorl.rt.Policy(str(policy_dir / "policy.aorlrt"))
    assert (policy.observation_size, policy.action_size) == (2, 2) and policy.lstm_size > 0
    controller = aorl.RuntimePolicy(policy_dir / "policy.aorlrt")
    env = aorl.TipTiltEnv(aorl.Scenario("vibrations", LINEAR).set("loop.episode_length", 200))
    obs, _ = env.reset(seed=4)
    controller.reset()
    policy.reset()
    previous = np.zeros(2, dtype=np.float32)
    for _ in range(200):
        expected = controller.act(obs, env.applied)
        command = policy.step(obs.astype(np.float32), env.applied.astype(np.float32))
        assert command.dtype == np.float32 and policy.status == "ok"
        np.testing.assert_array_equal(command, expected.astype(np.float32))
        obs, *_ = env.step(expected)
    assert policy.counters["steps"] == 200 and policy.counters["nonfinite_inputs"] == 0
    # A NaN observation is the runtime's fault path, not an exception: counted, fallback command (hold last).
    last = policy.step(np.zeros(2, dtype=np.float32), previous)
    held = policy.step(np.array([np.nan, 0.0], dtype=np.float32), previous)
    assert policy.status == "nonfinite_input" and policy.counters["nonfinite_inputs"] == 1
    np.testing.assert_array_equal(held, last)
    assert np.all(np.abs(held) <= policy.command_limit)
    assert aorl.rt.instruction_set()


def test_compare_returns_what_aorl_compare_writes(tmp_path):
    scenario = aorl.Scenario("vibrations", LINEAR)
    result = aorl.compare(scenario, seconds=1.0, seed=2, id_seconds=8.192, history=16, out=tmp_path / "py")
    sets = [a for k, v in LINEAR.items() for a in ("--set", f"{k}={v}")]
    run_aorl("compare", "--scenario", "vibrations", *sets, "--seconds", 1.0, "--seed", 2, "--id-seconds", 8.192,
             "--history", 16, "--no-report", "--out", tmp_path / "cli")
    cli = read_json(tmp_path / "cli" / "summary.json")
    for key in ("open_loop", "integrator", "lqg", "predictive", "bound"):
        assert result[key]["rms"] == cli[key]["rms"], key
        assert result[key]["rms_settled"] == cli[key]["rms_settled"], key
    assert result["integrator"]["gain"] == cli["integrator"]["gain"]
    assert result["identification"]["seed"] == 1002 and result["units"]["rms"] == "lambda/D"
    header, psd = read_csv(tmp_path / "cli" / "psd.csv")
    np.testing.assert_array_equal(result["psd"]["lqg"], psd[:, header.index("lqg")])
    assert "| LQG |" in result["table"]
    np.testing.assert_array_equal(result["telemetry"]["integrator"].residual,
                                  aorl.read_telemetry(tmp_path / "cli", "telemetry_integrator").residual)
    assert result["lqg"]["rms"] < result["integrator"]["rms"] < result["open_loop"]["rms"]
    assert result["bound"]["rms"] <= result["lqg"]["rms"]
