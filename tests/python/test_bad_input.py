"""Bad input raises Python exceptions with clear messages (the CLI's for scenarios), never a crash, and leaves the
environment as it was."""

import numpy as np
import pytest

import aorl
from conftest import run_aorl


@pytest.fixture
def env():
    e = aorl.TipTiltEnv(aorl.Scenario("vibrations").set("loop.episode_length", 20))
    e.reset(seed=1)
    return e


@pytest.mark.parametrize("action,error,message", [
    (np.zeros(3), ValueError, r"action: shape \(3,\) does not match the expected \(2,\)"),
    (np.zeros((2, 1)), ValueError, r"action: shape \(2, 1\) does not match"),
    (np.float64(0.1), ValueError, r"action: shape \(\) does not match"),
    ([[0.0, 0.1]], ValueError, r"shape \(1, 2\)"),
    (np.array(["a", "b"]), TypeError, r"action: dtype <U1 is not a real number type"),
    (np.array([1 + 1j, 0]), TypeError, r"dtype complex128 is not a real number type"),
    (np.array([True, False]), TypeError, r"dtype bool is not a real number type"),
    (np.array([object(), 1.0], dtype=object), TypeError, r"dtype object"),
    (np.array([np.nan, 0.0]), ValueError, r"action: \[nan, 0\] is not finite"),
    (np.array([0.0, -np.inf]), ValueError, r"action: \[0, -inf\] is not finite"),
    (None, TypeError, r"action"),
])
def test_bad_actions_raise_and_change_nothing(env, action, error, message):
    before = (env.frame, env.residual.copy(), env.correction.copy())
    with pytest.raises(error, match=message):
        env.step(action)
    assert env.frame == before[0]
    np.testing.assert_array_equal(env.residual, before[1])
    np.testing.assert_array_equal(env.correction, before[2])
    env.step(np.zeros(2))  # still usable
    assert env.frame == before[0] + 1


def test_accepted_action_types(env):
    # float32, integers and lists are real numbers: converted to float64.
    for action in (np.zeros(2, dtype=np.float32), np.array([0, 0]), [0.0, 0.0], (0, 0), np.zeros(4)[::2]):
        env.step(action)
    np.testing.assert_array_equal(env.applied, [0.0, 0.0])
    env.step(np.array([5.0, -5.0], dtype=np.float32))  # beyond the limit: clipped, as Box bounds say
    np.testing.assert_array_equal(env.applied, [1.0, -1.0])


def test_step_before_reset():
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\)"):
        aorl.TipTiltEnv("vibrations").step(np.zeros(2))
    with pytest.raises(RuntimeError, match=r"before reset"):
        aorl.VectorEnv("vibrations", 2).step(np.zeros((2, 2)))


def test_bad_reset_arguments(env):
    with pytest.raises(ValueError, match=r"seed -1: must be in \[0, 2\*\*64\)"):
        env.reset(seed=-1)
    with pytest.raises(TypeError, match=r"seed 1.5: expected a non-negative integer"):
        env.reset(seed=1.5)
    with pytest.raises(ValueError, match=r"reset options \['lag'\]"):
        env.reset(options={"lag": 2})
    with pytest.raises(ValueError, match="render_mode 'human'"):
        aorl.TipTiltEnv("vibrations", render_mode="human")


def test_vector_env_bad_actions_change_no_environment():
    venv = aorl.VectorEnv(aorl.Scenario("vibrations").set("sensor.model", "linear"), 4, seed=0)
    venv.reset()
    before = venv.residuals
    actions = np.zeros((4, 2))
    actions[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions\[3\]: \[0, nan\] is not finite"):
        venv.step(actions)
    with pytest.raises(ValueError, match=r"actions: shape \(3, 2\) does not match the expected \(4, 2\)"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"shape \(8,\) does not match the expected \(4, 2\)"):
        venv.step(np.zeros(8))
    with pytest.raises(TypeError, match=r"actions: dtype bool"):
        venv.step(np.zeros((4, 2), dtype=bool))
    np.testing.assert_array_equal(venv.residuals, before)
    venv.step(np.zeros((4, 2), dtype=np.float32))  # float32 and non-contiguous arrays are converted
    venv.step(np.zeros((4, 4))[:, ::2])
    with pytest.raises(ValueError, match="num_envs = 0"):
        aorl.VectorEnv("vibrations", 0)


def test_unknown_key_has_the_cli_message():
    scenario = aorl.Scenario("vibrations")
    with pytest.raises(aorl.Error) as caught:
        scenario.set("loop.lag_framez", 2)
    message = str(caught.value)
    assert "loop.lag_framez" in message
    cli = run_aorl("scenario", "show", "--scenario", "vibrations", "--set", "loop.lag_framez=2", check=False)
    assert cli.returncode != 0 and message in cli.stderr
    assert scenario.overrides == [] and scenario.lag_frames == 3  # unchanged
    assert isinstance(caught.value, ValueError)


@pytest.mark.parametrize("key,value,needle", [
    ("loop.lag_frames", -1, "loop.lag_frames"),
    ("loop.lag_frames", "three", "loop.lag_frames"),
    ("sensor.model", "camera", "camera"),
    ("disturbance.vibration.7.amplitude", 0.1, "disturbance.vibration"),
])
def test_bad_values_name_key_and_value(key, value, needle):
    with pytest.raises(aorl.Error, match=needle):
        aorl.Scenario("vibrations").set(key, value)


def test_scenario_file_errors_name_the_file(tmp_path):
    with pytest.raises(aorl.Error, match="missing.toml: scenario file not found"):
        aorl.Scenario(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[loop]\nrate_hz = "fast"\n')
    with pytest.raises(aorl.Error, match=r"bad.toml.*loop.rate_hz"):
        aorl.Scenario(bad)
    with pytest.raises(aorl.Error, match="nosuchpreset"):
        aorl.Scenario("nosuchpreset")
    with pytest.raises(TypeError, match="scenario: expected an aorl.Scenario"):
        aorl.TipTiltEnv(3)
    with pytest.raises(TypeError, match="scenario value"):
        aorl.Scenario("vibrations").set("loop.lag_frames", object())


def test_file_errors(tmp_path):
    with pytest.raises(aorl.Error, match="no telemetry.fits or telemetry.csv"):
        aorl.read_telemetry(tmp_path)
    table = tmp_path / "other.csv"
    table.write_text("a,b\n1,2\n")
    with pytest.raises(aorl.Error, match="other.csv: not a telemetry table, no column t_s"):
        aorl.read_telemetry(table)
    not_policy = tmp_path / "policy.aorlrt"
    not_policy.write_text("not a runtime policy")
    with pytest.raises(aorl.Error, match="policy.aorlrt"):
        aorl.rt.Policy(str(not_policy))
    with pytest.raises(aorl.Error, match="policy.aorlrt"):
        aorl.RuntimePolicy(not_policy)
    with pytest.raises(aorl.Error, match="nowhere"):
        aorl.TorchPolicy(tmp_path / "nowhere")


def test_controller_bad_input():
    c = aorl.Integrator(0.3)
    with pytest.raises(ValueError, match=r"observation: shape \(3,\)"):
        c.act(np.zeros(3))
    with pytest.raises(ValueError, match=r"previous_action: shape \(1,\)"):
        c.act(np.zeros(2), np.zeros(1))
    with pytest.raises(aorl.Error, match="gain"):
        aorl.Lqg(aorl.Scenario("vibrations"), seconds=1.0, gain=5.0)  # beyond the stability limit
