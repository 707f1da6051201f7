"""Gymnasium's MountainCarContinuous-v0 step rate: the reference for `readerlab bench tasks`.

    python3 tools/bench_gymnasium.py [--seconds 2]

Times `env.step` through `gymnasium.make` (with its wrappers, as a Python user meets it) and on
the unwrapped environment, with pre-drawn float32 actions, resetting at episode ends. Prints one
JSON object per measurement, like `readerlab bench tasks --json`.
"""
import argparse
import json
import time

import gymnasium
import numpy as np


def rate(env, seconds):
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(4096, 1)).astype(np.float32)
    env.reset(seed=0)
    steps = 0
    start = time.perf_counter()
    while True:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps / elapsed


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=2.0)
    a = p.parse_args()
    wrapped = gymnasium.make("MountainCarContinuous-v0")
    for name, env in [("gymnasium.make", wrapped), ("unwrapped", wrapped.unwrapped)]:
        print(json.dumps({"bench": "gymnasium", "task": "MountainCarContinuous-v0", "variant": name,
                          "gymnasium": gymnasium.__version__, "numpy": np.__version__,
                          "steps_per_second": rate(env, a.seconds)}))


if __name__ == "__main__":
    main()
