#!/usr/bin/env python3
"""A minimal learner on the vector environment, numpy only: augmented random search (Mania et al. 2018) of a linear
policy over the last observations and commands, started at the integrator, on the vibrations preset.

    PYTHONPATH=build/python python3 examples/python/learn.py [--iterations 30]

Each iteration flies 2 x `directions` perturbed policies, one per environment of a VectorEnv, for one episode;
each antithetic pair shares its disturbance realization (the same seed), and the policy steps along the
reward-weighted directions. The same linear map acts on x and y. Printed: the residual RMS of the current policy
on a held-out seed beside the optimal integrator's.
"""

import argparse

import numpy as np

import aorl

HISTORY = 4  # o_t .. o_{t-3} and a_{t-1} .. a_{t-4}


def features(obs_history, act_history):
    """(N, 2, 2 HISTORY): per environment and axis, the last observations (lambda/D) and commands (rad RMS)."""
    return np.concatenate([obs_history, act_history], axis=-1)


def run(venv, weights, seeds, frames, skip):
    """One episode per environment with its own weights (N, 2 HISTORY); mean reward per environment after `skip`
    frames, and the residual RMS."""
    n = venv.num_envs
    obs, _ = venv.reset(seed=seeds)
    obs_history = np.zeros((n, 2, HISTORY))
    act_history = np.zeros((n, 2, HISTORY))
    total = np.zeros(n)
    squared = np.zeros(n)
    for t in range(frames):
        obs_history = np.roll(obs_history, 1, axis=-1)
        obs_history[..., 0] = obs
        action = np.einsum("naf,nf->na", features(obs_history, act_history), weights)
        action = np.clip(action, -1.0, 1.0)  # the environment's action limit
        obs, reward, terminated, truncated, info = venv.step(action)
        act_history = np.roll(act_history, 1, axis=-1)
        act_history[..., 0] = action
        if t >= skip:
            total += reward
            squared += np.sum(venv.residuals**2, axis=1)
    return total / (frames - skip), np.sqrt(squared / (frames - skip))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--directions", type=int, default=16)
    parser.add_argument("--step", type=float, default=0.02, help="learning rate")
    parser.add_argument("--noise", type=float, default=0.03, help="perturbation size")
    parser.add_argument("--frames", type=int, default=1000, help="frames per episode")
    args = parser.parse_args()

    frames, skip = args.frames, 100
    scenario = aorl.Scenario("vibrations").set("sensor.model", "linear").set("loop.episode_length", frames)
    integrator = aorl.Integrator.optimal(scenario, seed=1000)
    reference = aorl.simulate(scenario, integrator, frames / scenario.rate_hz, 999).rms(skip_frames=skip)["rms"]
    print(f"optimal integrator (g={integrator.gain:.3f}): RMS {reference:.4f} lambda/D on the held-out seed")

    d = args.directions
    venv = aorl.VectorEnv(scenario, 2 * d)
    test = aorl.VectorEnv(scenario, 1)
    # Start at the integrator: a_t = g c o_t, c = pi/2 rad RMS per lambda/D.
    weights = np.zeros(2 * HISTORY)
    weights[0] = integrator.gain * np.pi / 2
    rng = np.random.default_rng(0)
    for iteration in range(args.iterations):
        delta = rng.normal(size=(d, weights.size))
        candidates = np.concatenate([weights + args.noise * delta, weights - args.noise * delta])
        seeds = np.tile(1 + iteration * d + np.arange(d), 2)  # pair j shares seed j
        rewards, _ = run(venv, candidates, seeds, frames, skip)
        plus, minus = rewards[:d], rewards[d:]
        sigma = np.concatenate([plus, minus]).std() + 1e-12
        weights = weights + args.step / (d * sigma) * ((plus - minus) @ delta)
        _, rms = run(test, weights[None, :], [999], frames, skip)
        print(f"iteration {iteration + 1:3d}: RMS {rms[0]:.4f} lambda/D ({rms[0] / reference:.2f}x the integrator)")


if __name__ == "__main__":
    main()
