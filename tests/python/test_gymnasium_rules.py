"""Gymnasium's environment-checker rules (gymnasium.utils.env_checker), written as tests, for TipTiltEnv and
VectorEnv; gymnasium's own check_env too when gymnasium is importable."""

import inspect
import pydoc

import numpy as np
import pytest

import aorl

SCENARIOS = ["vibrations", "powerlaw"]


def short(name, frames=50, **keys):
    scenario = aorl.Scenario(name).set("loop.episode_length", frames)
    for key, value in keys.items():
        scenario.set(key.replace("__", "."), value)
    return scenario


@pytest.mark.parametrize("name", SCENARIOS)
def test_reset_and_step_signatures_and_types(name):
    env = aorl.TipTiltEnv(short(name))
    parameters = inspect.signature(env.reset).parameters
    assert parameters["seed"].kind == inspect.Parameter.KEYWORD_ONLY and parameters["seed"].default is None
    assert parameters["options"].kind == inspect.Parameter.KEYWORD_ONLY and parameters["options"].default is None
    result = env.reset(seed=3)
    assert isinstance(result, tuple) and len(result) == 2
    obs, info = result
    assert isinstance(obs, np.ndarray) and obs.dtype == env.observation_space.dtype == np.float64
    assert obs.shape == env.observation_space.shape == (2,)
    assert obs in env.observation_space
    assert isinstance(info, dict) and isinstance(info["runaway"], bool) and info["episode_seed"] == 3
    step = env.step(env.action_space.sample())
    assert isinstance(step, tuple) and len(step) == 5
    obs, reward, terminated, truncated, info = step
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float64 and obs in env.observation_space
    assert isinstance(reward, float) and np.isfinite(reward) and reward <= 0.0
    assert reward == pytest.approx(-np.sum(obs**2) / 4.0**2, rel=1e-12)  # reward.scale = 4 lambda/D
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert not terminated and not truncated
    assert isinstance(info, dict) and isinstance(info["runaway"], bool)


def test_spaces():
    env = aorl.TipTiltEnv(aorl.Scenario("vibrations").set("loop.action_limit_rad", 0.25))
    a = env.action_space
    assert a.shape == (2,) and a.dtype == np.float64
    np.testing.assert_array_equal(a.low, [-0.25, -0.25])
    np.testing.assert_array_equal(a.high, [0.25, 0.25])
    assert env.observation_space.shape == (2,) and not env.observation_space.is_bounded()
    a.seed(5)
    samples = np.array([a.sample() for _ in range(200)])
    assert all(s in a for s in samples) and samples.min() < -0.2 and samples.max() > 0.2
    assert np.array([0.3, 0.0]) not in a and np.array([np.nan, 0.0]) not in a and np.zeros(3) not in a
    if not aorl.spaces.have_gymnasium():
        assert isinstance(a, aorl.Box)


def test_seeding_determinism_and_np_random():
    env = aorl.TipTiltEnv(short("powerlaw", sensor__noise_rms=0.05))
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, size=(40, 2))

    def episode(**reset):
        obs, _ = env.reset(**reset)
        return np.array([obs] + [env.step(a)[0] for a in actions])

    first = episode(seed=123)
    rng_state = env.unwrapped._np_random.bit_generator.state
    other = episode(seed=124)
    again = episode(seed=123)
    np.testing.assert_array_equal(first, again)  # bit for bit
    assert env.unwrapped._np_random.bit_generator.state == rng_state
    assert not np.array_equal(first, other)
    env.reset(seed=456)
    assert env.unwrapped._np_random.bit_generator.state != rng_state
    # Unseeded resets continue the seed sequence: s, s + 1, ...
    env.reset(seed=123)
    following = episode()
    np.testing.assert_array_equal(following, other)
    assert env.reset()[1]["episode_seed"] == 125
    # The constructor's seed is the first reset's.
    np.testing.assert_array_equal(aorl.TipTiltEnv(short("powerlaw", sensor__noise_rms=0.05), seed=123).reset()[0],
                                  first[0])


def test_unseeded_environments_differ():
    a, b = aorl.TipTiltEnv("powerlaw"), aorl.TipTiltEnv("powerlaw")
    assert a.reset()[1]["episode_seed"] != b.reset()[1]["episode_seed"]
    assert not np.array_equal(a.disturbance, b.disturbance)


def test_no_state_shared_between_two_envs():
    scenario = short("vibrations", 80, sensor__noise_rms=0.03)
    actions = np.random.default_rng(1).uniform(-0.05, 0.05, size=(80, 2))

    def alone(seed, sign):
        env = aorl.TipTiltEnv(scenario)
        obs, _ = env.reset(seed=seed)
        return np.array([obs] + [env.step(sign * a)[0] for a in actions])

    one, two = aorl.TipTiltEnv(scenario), aorl.TipTiltEnv(scenario)
    runs = [[one.reset(seed=1)[0]], [two.reset(seed=2)[0]]]
    for a in actions:  # stepped in turns, with other seeds and other actions
        runs[0].append(one.step(a)[0])
        runs[1].append(two.step(-a)[0])
    np.testing.assert_array_equal(np.array(runs[0]), alone(1, 1.0))
    np.testing.assert_array_equal(np.array(runs[1]), alone(2, -1.0))


def test_truncation_at_episode_length_then_reset_required():
    env = aorl.TipTiltEnv(short("vibrations", 30))
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[3] for _ in range(30)]
    assert flags == [False] * 29 + [True]
    assert env.frame == 30
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2))
    env.reset()
    assert env.frame == 0 and not env.step(np.zeros(2))[3]


def test_runaway_flag_in_info():
    # A corrector driven hard one way leaves the optics' field of view: the step says so in info.
    env = aorl.TipTiltEnv(short("vibrations", 200))
    env.reset(seed=0)
    flags = [env.step(np.ones(2))[4]["runaway"] for _ in range(200)]
    assert not flags[0] and flags[-1]
    assert np.abs(env.residual).max() > env.scenario.get("optics.focal_num_airy") - 1.0


def test_vector_env_shapes_types_and_spaces():
    venv = aorl.VectorEnv(short("vibrations"), num_envs=5, seed=7)
    obs, info = venv.reset()
    assert obs.shape == (5, 2) and obs.dtype == np.float64 and obs in venv.observation_space
    assert venv.single_action_space.shape == (2,) and venv.action_space.shape == (5, 2)
    np.testing.assert_array_equal(info["episode_seed"], [7, 8, 9, 10, 11])
    obs, rewards, terminated, truncated, info = venv.step(venv.action_space.sample())
    assert obs.shape == (5, 2) and rewards.shape == (5,) and rewards.dtype == np.float64
    assert terminated.dtype == bool and truncated.dtype == bool and info["runaway"].dtype == bool
    assert info["_runaway"].all()
    assert venv.metadata["autoreset_mode"] in ("NextStep",) or "NEXT_STEP" in str(venv.metadata["autoreset_mode"])


def test_help_shows_the_api():
    text = pydoc.render_doc(aorl.TipTiltEnv, renderer=pydoc.plaintext)
    for needle in ("reset(seed=None, options=None)", "step(action)", "truncated", "runaway", "aorl simulate"):
        assert needle in text
    assert "next-step" in pydoc.render_doc(aorl.VectorEnv, renderer=pydoc.plaintext)
    assert "act(" in pydoc.render_doc(aorl.Integrator, renderer=pydoc.plaintext)


def test_gymnasium_check_env():
    gymnasium = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env
    check_env(aorl.TipTiltEnv(short("vibrations")), skip_render_check=True)
    assert isinstance(aorl.TipTiltEnv("vibrations"), gymnasium.Env)


def test_vector_env_releases_the_gil_while_stepping():
    # While one thread is inside a long VectorEnv.step, another Python thread keeps running: its largest pause is
    # far below the step's duration (with the GIL held, it would wait for the whole step).
    import threading
    import time
    venv = aorl.VectorEnv("vibrations", 2048, seed=0)
    venv.reset()
    actions = np.zeros((2048, 2))
    start = time.perf_counter()
    venv.step(actions)
    duration = time.perf_counter() - start
    stamps = []
    worker = threading.Thread(target=lambda: [venv.step(actions) for _ in range(3)])
    worker.start()
    while worker.is_alive():
        stamps.append(time.perf_counter())
    worker.join()
    assert len(stamps) > 100
    assert np.diff(stamps).max() < 0.5 * duration
