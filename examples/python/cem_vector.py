"""A single-file training loop on readerlab's vector environment, in the style of CleanRL:
the cross-entropy method over a linear policy, NumPy only, on readerlab/MountainCarContinuous-v0.

    python examples/python/cem_vector.py [--iterations 10] [--population 64] [--seed 0]

Each iteration evaluates a population of policies ``a = tanh(W·obs + b)`` for one episode each,
all at once: sub-environment i of ``readerlab.make_vec`` runs policy i. The best tenth become the
next iteration's mean and spread. The fully observed car is solved in a few iterations (a policy
that pushes with the velocity swings it up the hill); the vector environment's next-step
autoreset is handled by freezing each sub-environment's return at its first episode end.
"""
import argparse

import numpy as np

import readerlab


def evaluate(env, weights, seed):
    """Return of one episode of each policy (row i of ``weights`` drives sub-environment i)."""
    n, obs_size = env.num_envs, env.single_observation_space.shape[0]
    w, b = weights[:, :obs_size], weights[:, obs_size:]
    obs, _ = env.reset(seed=seed)
    returns = np.zeros(n)
    running = np.ones(n, dtype=bool)
    while running.any():
        actions = np.tanh(np.sum(w * obs, axis=1, keepdims=True) + b).astype(np.float32)
        obs, rewards, terminated, truncated, _ = env.step(actions)
        returns += np.where(running, rewards, 0.0)
        running &= ~(terminated | truncated)
    return returns


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--population", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    env = readerlab.make_vec("readerlab/MountainCarContinuous-v0", num_envs=args.population)
    rng = np.random.default_rng(args.seed)
    size = env.single_observation_space.shape[0] + 1
    mean, std = np.zeros(size), np.full(size, 10.0)
    elite = max(2, args.population // 10)
    history = []
    for iteration in range(args.iterations):
        weights = mean + std * rng.standard_normal((args.population, size))
        returns = evaluate(env, weights, seed=args.seed * 10_000 + iteration * args.population)
        best = weights[np.argsort(returns)[-elite:]]
        mean, std = best.mean(axis=0), best.std(axis=0) + 0.1
        history.append(float(np.sort(returns)[-elite:].mean()))
        print(f"iteration {iteration}: mean return {returns.mean():8.2f}, elite {history[-1]:8.2f}", flush=True)
    final = evaluate(env, np.tile(mean, (args.population, 1)), seed=123)
    print(f"the mean policy over {args.population} episodes: return {final.mean():.2f}, reached the flag in {(final > 0).mean():.0%}")
    return final


if __name__ == "__main__":
    main()
