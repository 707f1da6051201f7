"""Stable-Baselines3's SAC on readerlab's continuous mountain car, made by SB3's own
``make_vec_env`` from the Gymnasium id with no extra arguments (it asks for
``render_mode="rgb_array"``, which every readerlab environment draws), for a few thousand steps.

    python examples/python/sb3_sac_mountain_car.py --steps 3000

Needs ``stable-baselines3`` and ``torch`` (tools/torch-env.sh installs both into ./.venv-torch).
A few thousand steps show the loop working; solving the car takes SAC tens of thousands.
"""

import argparse

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env

import readerlab  # noqa: F401  (registers the readerlab/ Gymnasium ids)

ENV_ID = "readerlab/MountainCarContinuous-v0"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="environment steps to learn from")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (SAC's small networks gain nothing from more)")
    args = parser.parse_args(argv)
    # On a machine whose cores are busy, torch's default of one thread per core made each
    # learning step ten times slower here (the threads wait on each other), not faster.
    torch.set_num_threads(args.threads)

    env = make_vec_env(ENV_ID)
    env.seed(args.seed)
    model = SAC("MlpPolicy", env, learning_starts=500, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.steps)

    # One greedy episode of the learned policy, and a picture of where it ended.
    obs, total, done = env.reset(), 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, dones, infos = env.step(action)
        total += float(reward[0])
        done = bool(dones[0])
    frame = env.render()
    print(f"{ENV_ID}: SAC after {args.steps} steps, greedy episode return {total:.2f}; picture {frame.shape} {frame.dtype}")
    return total, np.asarray(frame)


if __name__ == "__main__":
    main()
