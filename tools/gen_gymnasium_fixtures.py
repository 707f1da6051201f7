#!/usr/bin/env python3
"""Record reference trajectories of Gymnasium's MountainCarContinuous-v0.

Writes tests/fixtures/gymnasium/mountain_car_continuous.json, which
tests/gymnasium_fidelity.rs replays through readerlab's MountainCar.

Run with the project's environment:

    $(tools/python-env.sh) tools/gen_gymnasium_fixtures.py

Every case starts from `env.reset(seed=..., options={"low": x, "high": x})`. That goes through
the ordinary reset path: the unwrapped state is then a float64 array [x, 0.0], exactly as after
a reset without options (the script checks this). Setting `env.unwrapped.state` by hand would
risk a different dtype, so it is not used. Two cases use plain seeded resets and record the
float64 start they drew.

Actions are float32 (the action space's dtype) and are recorded as the exact value of the
float32 (Python's repr of the widened double). Observations are float32, recorded the same way;
rewards are Python floats (double), recorded by repr. Every printed number parses back to the
identical value.

Each step row is [action, x, v, reward, terminated, truncated]. Cases that terminate stop at the
terminating step; the others run to the TimeLimit of 999 steps.
"""

import json
import math
import os
import sys
import warnings

import numpy as np

import gymnasium as gym

F32 = np.float32
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures", "gymnasium",
                   "mountain_car_continuous.json")
STEPS = 999


def num(value):
    """Exact decimal of a float32 or float64 (shortest repr that round-trips the double)."""
    return repr(float(value))


def run_case(name, description, start, policy, seed=0):
    """Roll out one episode. `policy(step, obs) -> float` (rounded to float32 here), or None
    for a plain seeded reset without options."""
    env = gym.make("MountainCarContinuous-v0")
    assert env.spec.max_episode_steps == STEPS
    if start is None:
        obs, _ = env.reset(seed=seed)
    else:
        obs, _ = env.reset(seed=seed, options={"low": start, "high": start})
    state = env.unwrapped.state
    assert state.dtype == np.float64, state.dtype
    start_x = float(state[0])
    if start is not None:
        assert start_x == start
    rows = []
    terminated_at = None
    for t in range(STEPS):
        a = F32(policy(t, obs))
        obs, reward, terminated, truncated, _ = env.step(np.array([a], dtype=np.float32))
        assert obs.dtype == np.float32
        rows.append([float(a), float(obs[0]), float(obs[1]), float(reward), bool(terminated), bool(truncated)])
        if terminated:
            terminated_at = t + 1
            break
        if truncated:
            break
    env.close()
    xs = np.array([r[1] for r in rows], dtype=np.float32)
    vs = np.array([r[2] for r in rows], dtype=np.float32)
    stats = {
        "steps": len(rows),
        "terminated_at": terminated_at,
        "clipped_actions": int(sum(1 for r in rows if abs(r[0]) > 1.0)),
        "left_wall_steps": int(np.sum(xs == F32(-1.2))),
        "right_edge_steps": int(np.sum(xs == F32(0.6))),
        "velocity_clipped_steps": int(np.sum(np.abs(vs) == F32(0.07))),
        "min_x": float(xs.min()),
        "max_x": float(xs.max()),
        "max_abs_v": float(np.abs(vs).max()),
    }
    if terminated_at is not None:
        last_x = F32(rows[-1][1])
        stats["final_x_below_goal_in_double"] = bool(float(last_x) < 0.45)
    return {
        "name": name,
        "description": description,
        "start_position": start_x,
        "reset_observation": [float(obs0) for obs0 in np.array(state, dtype=np.float32)],
        "stats": stats,
        "steps": rows,
    }


def random_policy(seed, low, high):
    rng = np.random.default_rng(seed)
    actions = rng.uniform(low, high, STEPS).astype(np.float32)
    return lambda t, obs: actions[t]


def pump(gain):
    """Energy pumping: push in the direction of motion."""
    return lambda t, obs: gain if obs[1] >= 0 else -gain


def pump_then_left(steps, force):
    """Pump for a while, then push left into the wall."""
    def policy(t, obs):
        if t < steps:
            return 1.0 if obs[1] >= 0 else -1.0
        return force
    return policy


def creep(target_v):
    """Drive the car with a velocity of about target_v: the action cancels gravity and the
    velocity error. Near the goal this moves the float32 position by about one ulp per step."""
    def policy(t, obs):
        x, v = float(obs[0]), float(obs[1])
        gravity = 0.0025 * math.cos(3 * x)
        return (gravity + (target_v - v)) / 0.0015
    return policy


def mixed_big(seed):
    """Large actions: +-3, values just beyond and just within +-1, exact +-1, and random [-3, 3]."""
    rng = np.random.default_rng(seed)
    special = [3.0, -3.0, 1.0, -1.0, float(np.nextafter(F32(1), F32(2))), float(np.nextafter(F32(-1), F32(-2))),
               float(np.nextafter(F32(1), F32(0))), float(np.nextafter(F32(-1), F32(0))), 1.5, -2.25, 0.0]
    choices = rng.integers(0, 3, STEPS)
    picks = rng.integers(0, len(special), STEPS)
    uniform = rng.uniform(-3, 3, STEPS)
    actions = [special[p] if c == 0 else (uniform[i] if c == 1 else (3.0 if (i // 40) % 2 == 0 else -3.0))
               for i, (c, p) in enumerate(zip(choices, picks))]
    actions = np.array(actions, dtype=np.float32)
    return lambda t, obs: actions[t]


def main():
    warnings.simplefilter("ignore")
    cases = []
    for i, start in enumerate([-0.6, -0.55, -0.5234567, -0.47, -0.4]):
        cases.append(run_case(f"random-{i}", "uniform random float32 actions in [-1, 1]", start,
                              random_policy(100 + i, -1.0, 1.0)))
    cases.append(run_case("random-wide", "uniform random float32 actions in [-3, 3]", -0.5, random_policy(7, -3.0, 3.0)))
    cases.append(run_case("big-mixed", "+-3 in blocks, exact +-1, neighbours of +-1, random [-3, 3]", -0.45, mixed_big(8)))
    cases.append(run_case("zero", "zero action throughout", -0.5, lambda t, obs: 0.0))
    cases.append(run_case("zero-from-left-wall", "zero action, starting at the left wall", -1.2, lambda t, obs: 0.0))
    cases.append(run_case("left-exact", "constant -1 (exactly the bound: the float32 path)", -1.2, lambda t, obs: -1.0))
    cases.append(run_case("left-clipped", "constant -2 (clipped to the double -1.0)", -1.2, lambda t, obs: -2.0))
    cases.append(run_case("pump-then-left", "pump 60 steps, then push -1 into the left wall", -0.5, pump_then_left(60, -1.0)))
    cases.append(run_case("pump-then-left-clipped", "pump 60 steps, then push -3 into the left wall", -0.55, pump_then_left(60, -3.0)))
    cases.append(run_case("top-left-push", "from the right edge 0.6, push -1 down into the left wall", 0.6,
                          lambda t, obs: -1.0 if t < 400 else 0.0))
    for i, (start, gain) in enumerate([(-0.5, 1.0), (-0.6, 0.6), (-0.42, 1.5), (-0.58, 3.0)]):
        cases.append(run_case(f"pump-{i}", f"energy pumping with gain {gain}: reaches the goal", start, pump(gain)))
    cases.append(run_case("start-at-right-edge", "start at 0.6 with zero action: terminates on the first (float64) step", 0.6,
                          lambda t, obs: 0.0))
    cases.append(run_case("start-near-goal-push", "start at 0.4, push +1", 0.4, lambda t, obs: 1.0))
    cases.append(run_case("start-near-goal-back", "start at 0.45, zero action: rolls back, no termination", 0.45,
                          lambda t, obs: 0.0))
    cases.append(run_case("seeded-reset-1", "plain reset(seed=1), random actions", None, random_policy(11, -1.0, 1.0), seed=1))
    cases.append(run_case("seeded-reset-2", "plain reset(seed=2), pumping", None, pump(1.0), seed=2))

    # Creeping up to the goal with tiny velocities: the float32 position advances about one ulp
    # (2^-25) a step and lands exactly on float32(0.45) = 0.44999998807907104, which is below the
    # goal in double precision but counts as reaching it under NumPy 2's float32 comparison.
    for i, (start, target_v) in enumerate([(0.4499990, 2e-8), (0.4499995, 3e-8), (0.449999, 1e-9)]):
        cases.append(run_case(f"creep-{i}", f"creep towards the goal at about {target_v} per step", start, creep(target_v)))
    cases.append(run_case("creep-negative", "hover just below the goal with tiny negative velocity", 0.4499999,
                          creep(-1e-9)))
    at_goal = float(F32(0.45))  # 0.44999998807907104: on the goal in float32, below it in double
    cases.append(run_case("hover-at-goal-negative", "start on float32(0.45), tiny negative velocity: never terminates",
                          at_goal, creep(-1e-9)))
    cases.append(run_case("hover-at-goal-zero", "start on float32(0.45), aim for zero velocity (ends up tiny negative)",
                          at_goal, creep(0.0)))
    cases.append(run_case("hover-at-goal-positive",
                          "start on float32(0.45), tiny positive velocity: not a goal on the float64 first step "
                          "(0.449999988 < 0.45), a goal on the second (float32 comparison)", at_goal, creep(1e-9)))

    data = {
        "source": "gymnasium.make('MountainCarContinuous-v0'), TimeLimit 999; generated by tools/gen_gymnasium_fixtures.py",
        "gymnasium_version": gym.__version__,
        "numpy_version": np.__version__,
        "python_version": sys.version.split()[0],
        "row": ["action", "x", "v", "reward", "terminated", "truncated"],
        "cases": cases,
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        f.write(dump(data))
    for c in cases:
        print(f"{c['name']:24} start={c['start_position']!r:22} {c['stats']}")
    print(f"wrote {os.path.normpath(OUT)} ({os.path.getsize(OUT)} bytes)")


def dump(data):
    """JSON with one step row per line (compact, still readable and diffable)."""
    out = ["{"]
    for key in ["source", "gymnasium_version", "numpy_version", "python_version", "row"]:
        out.append(f"  {json.dumps(key)}: {json.dumps(data[key])},")
    out.append('  "cases": [')
    for ci, case in enumerate(data["cases"]):
        out.append("    {")
        for key in ["name", "description"]:
            out.append(f"      {json.dumps(key)}: {json.dumps(case[key])},")
        out.append(f'      "start_position": {num(case["start_position"])},')
        out.append(f'      "reset_observation": [{", ".join(num(v) for v in case["reset_observation"])}],')
        out.append(f'      "stats": {json.dumps(case["stats"])},')
        out.append('      "steps": [')
        rows = case["steps"]
        for ri, r in enumerate(rows):
            comma = "," if ri + 1 < len(rows) else ""
            out.append(f"        [{num(r[0])}, {num(r[1])}, {num(r[2])}, {num(r[3])}, "
                       f"{json.dumps(r[4])}, {json.dumps(r[5])}]{comma}")
        out.append("      ]")
        out.append("    }" + ("," if ci + 1 < len(data["cases"]) else ""))
    out.append("  ]")
    out.append("}")
    text = "\n".join(out) + "\n"
    json.loads(text)
    return text


if __name__ == "__main__":
    main()
