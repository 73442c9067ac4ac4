#!/usr/bin/env python3
"""Fly the optimal integrator and a trained policy (through the real-time runtime) in a Python loop; print their RMS.

    PYTHONPATH=build/python python3 examples/python/fly.py [--policy runs/main/train/policy] [--seconds 5]

The policy is a folder written by `aorl train` (scripts/main-job writes runs/main/train/policy) or a .aorlrt file; without
one, the integrator flies alone. Both controllers see the same disturbance realization (one seed).
"""

import argparse
import pathlib

import numpy as np

import aorl


def fly(env, controller, seed):
    """One episode of the closed loop: observe, act, step. Returns the residual RMS, lambda/D."""
    obs, info = env.reset(seed=seed)
    controller.reset()
    residuals = [env.residual]
    truncated = False
    while not truncated:
        action = controller.act(obs, env.applied)  # a_t from o_t and the command applied at the previous frame
        obs, reward, terminated, truncated, info = env.step(action)
        residuals.append(env.residual)
    r = np.array(residuals[:-1])  # frames 0 .. T-1, as `aorl simulate` records them
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1))))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="vibrations", help="preset or TOML file")
    parser.add_argument("--policy", default="runs/main/train/policy", help="trained policy folder or .aorlrt file")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    scenario = aorl.Scenario(args.scenario)
    scenario.set("loop.episode_length", int(round(args.seconds * scenario.rate_hz)))
    env = aorl.TipTiltEnv(scenario)
    # The gain is tuned on another realization (seed + 1000) than the one flown, as `aorl compare` does.
    integrator = aorl.Integrator.optimal(scenario, seed=args.seed + 1000)
    print(f"{scenario.name}, {args.seconds:g} s, seed {args.seed}:")
    print(f"  integrator g={integrator.gain:.3f}  RMS {fly(env, integrator, args.seed):.4f} lambda/D")
    if pathlib.Path(args.policy).exists():
        policy = aorl.RuntimePolicy(args.policy)
        rms = fly(env, policy, args.seed)
        print(f"  policy (runtime)      RMS {rms:.4f} lambda/D  ({policy.info['policy_source']})")
    else:
        print(f"  no policy at {args.policy}: train one with scripts/main-job or `aorl train`, or pass --policy")


if __name__ == "__main__":
    main()
