"""Step rates of readerlab's Python environments beside Gymnasium's MountainCarContinuous-v0.

    python3 tools/bench_python.py [--seconds 2] [--num-envs 1024] [--rust JSON_LINES]

Times, with pre-drawn float32 actions in [-1, 1] and resets at episode ends:
  * readerlab/MountainCarContinuous-v0 `step` on the environment itself (``env.unwrapped``) and
    through ``gymnasium.make`` (its OrderEnforcing and PassiveEnvChecker wrappers);
  * ``readerlab.make_vec`` at ``--num-envs`` (steps of all sub-environments per second);
  * Gymnasium's own MountainCarContinuous-v0, through ``gymnasium.make`` and unwrapped, and its
    SyncVectorEnv at the same size;
  * every readerlab id's ``make_vec`` at ``--thread-envs`` sub-environments on each of
    ``--threads`` threads (default 1 and 2), and the speed-up over one thread.
Prints one JSON object per measurement, then a summary. ``--rust`` takes the output of
``readerlab bench tasks --json`` (measured in the same run) for the per-step overhead of Python
over the Rust step; tools/bench_python.sh runs both.
"""
import argparse
import json
import time

import gymnasium
import numpy as np

import readerlab


def single_rate(env, seconds):
    actions = np.random.default_rng(0).uniform(-1, 1, size=(4096, 1)).astype(np.float32)
    env.reset(seed=0)
    step, reset = env.step, env.reset
    steps = 0
    start = time.perf_counter()
    while True:
        for a in actions:
            _, _, terminated, truncated, _ = step(a)
            if terminated or truncated:
                reset()
        steps += len(actions)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps / elapsed


def vector_rate(env, seconds):
    n = env.num_envs
    batches = [np.random.default_rng(i).uniform(-1, 1, size=env.action_space.shape).astype(np.float32) for i in range(8)]
    env.reset(seed=0)
    step = env.step
    calls = 0
    start = time.perf_counter()
    while True:
        for a in batches:
            step(a)  # autoreset: no reset calls needed
        calls += len(batches)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * n / elapsed


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--rust", default="", help="JSON lines from `readerlab bench tasks --json`")
    p.add_argument("--threads", default="1,2", help="thread counts for the per-task vector rates")
    p.add_argument("--thread-envs", type=int, default=32, help="sub-environments for the per-task vector rates")
    a = p.parse_args()
    n = a.num_envs
    common = {"gymnasium": gymnasium.__version__, "numpy": np.__version__, "readerlab": readerlab.__version__}
    ours = gymnasium.make("readerlab/MountainCarContinuous-v0")
    theirs = gymnasium.make("MountainCarContinuous-v0")
    runs = [
        ("readerlab", "env.unwrapped", 1, lambda s: single_rate(ours.unwrapped, s)),
        ("readerlab", "gymnasium.make", 1, lambda s: single_rate(ours, s)),
        ("readerlab", "make_vec", n, lambda s: vector_rate(readerlab.make_vec("MountainCarContinuous-v0", num_envs=n), s)),
        ("gymnasium", "gymnasium.make", 1, lambda s: single_rate(theirs, s)),
        ("gymnasium", "unwrapped", 1, lambda s: single_rate(theirs.unwrapped, s)),
        ("gymnasium", "SyncVectorEnv", n, lambda s: vector_rate(gymnasium.make_vec("MountainCarContinuous-v0", num_envs=n, vectorization_mode="sync"), s)),
    ]
    rates = {}
    for impl, variant, num_envs, run in runs:
        rate = run(a.seconds)
        rates[(impl, variant)] = rate
        print(json.dumps({"bench": "python", "impl": impl, "task": "MountainCarContinuous-v0", "variant": variant,
                          "num_envs": num_envs, "steps_per_second": rate, **common}), flush=True)

    ref = rates[("gymnasium", "gymnasium.make")]
    print(f"\nGymnasium MountainCarContinuous-v0 via gymnasium.make: {ref / 1e3:.0f} k steps/s "
          f"(unwrapped {rates[('gymnasium', 'unwrapped')] / 1e3:.0f} k, SyncVectorEnv N={n} {rates[('gymnasium', 'SyncVectorEnv')] / 1e3:.0f} k)")
    rust = None
    for line in a.rust.splitlines():
        j = json.loads(line)
        if j.get("task") == "mountain-car-continuous":
            rust = j["steps_per_second"]
    if rust:
        print(f"Rust step (readerlab bench tasks): {1e9 / rust:.1f} ns ({rust / 1e6:.1f} M steps/s)")
    for variant in ("env.unwrapped", "gymnasium.make"):
        r = rates[("readerlab", variant)]
        extra = f", {1e6 / r - 1e6 / rust:.2f} us more than the Rust step (target <= 2 us)" if rust else ""
        print(f"readerlab single env step ({variant}): {1e6 / r:.2f} us = {r / 1e3:.0f} k steps/s = {r / ref:.2f}x Gymnasium{extra}")
    v = rates[("readerlab", "make_vec")]
    print(f"readerlab make_vec N={n}: {v / 1e6:.1f} M steps/s (target >= 10 M) = {v / ref:.0f}x Gymnasium, "
          f"{v / rates[('gymnasium', 'SyncVectorEnv')]:.0f}x its SyncVectorEnv")

    threads = [int(t) for t in a.threads.split(",")]
    m = a.thread_envs
    for id in readerlab.ENV_IDS:
        by_threads = {}
        for t in threads:
            by_threads[t] = vector_rate(readerlab.make_vec(id, num_envs=m, num_threads=t), a.seconds)
            print(json.dumps({"bench": "python", "impl": "readerlab", "task": id, "variant": "make_vec threads",
                              "num_envs": m, "num_threads": t, "steps_per_second": by_threads[t], **common}), flush=True)
        base = by_threads[threads[0]]
        line = ", ".join(f"{t} threads {r / 1e3:.1f} k steps/s ({r / base:.2f}x)" for t, r in by_threads.items())
        print(f"{id} make_vec N={m}: {line}")


if __name__ == "__main__":
    main()
