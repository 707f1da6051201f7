#!/usr/bin/env python3
"""Read readerlab demonstration sets with pyarrow, as any LeRobot / pandas user would, and check
them against what the Rust side wrote (tests/demos_dataset.rs writes the expectation file).

Usage: check_dataset.py EXPECTED.json   (a list of {dir, observation_names, action_names,
control_period, episodes: [{observations (L+1 rows), actions, rewards, truncated}]})
"""
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

COLUMNS = [
    "observation.state", "action", "next.reward", "next.done", "next.truncated",
    "next.observation.state", "timestamp", "frame_index", "episode_index", "index", "task_index",
]


def check_set(expected):
    root = Path(expected["dir"])
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v2.1", info["codebase_version"]
    episodes = expected["episodes"]
    assert info["total_episodes"] == len(episodes)
    obs_n, act_n = len(expected["observation_names"]), len(expected["action_names"])
    assert info["features"]["observation.state"]["shape"] == [obs_n]
    assert info["features"]["observation.state"]["names"] == expected["observation_names"]
    assert info["features"]["action"]["names"] == expected["action_names"]
    lines = [json.loads(l) for l in (root / "meta" / "episodes.jsonl").read_text().splitlines()]
    first_index = 0
    for i, want in enumerate(episodes):
        path = root / info["data_path"].format(episode_chunk=i // info["chunks_size"], episode_index=i)
        table = pq.read_table(path)
        assert table.column_names == COLUMNS, table.column_names
        schema = table.schema
        assert schema.field("observation.state").type == pa.list_(pa.float32(), obs_n), schema
        assert schema.field("action").type == pa.list_(pa.float32(), act_n), schema
        assert schema.field("next.reward").type == pa.float64()
        assert schema.field("next.done").type == pa.bool_()
        assert schema.field("timestamp").type == pa.float32()
        for name in ["frame_index", "episode_index", "index", "task_index"]:
            assert schema.field(name).type == pa.int64(), name
        length = len(want["rewards"])
        assert table.num_rows == length == lines[i]["length"]
        obs = np.array(table.column("observation.state").to_pylist(), dtype=np.float32)
        next_obs = np.array(table.column("next.observation.state").to_pylist(), dtype=np.float32)
        want_obs = np.array(want["observations"], dtype=np.float32)
        assert obs.shape == (length, obs_n), obs.shape
        assert np.array_equal(obs, want_obs[:-1]) and np.array_equal(next_obs, want_obs[1:]), f"{path}: observations"
        acts = np.array(table.column("action").to_pylist(), dtype=np.float32)
        assert np.array_equal(acts, np.array(want["actions"], dtype=np.float32).reshape(length, act_n)), f"{path}: actions"
        assert table.column("next.reward").to_pylist() == want["rewards"], f"{path}: rewards"
        done = table.column("next.done").to_pylist()
        assert done == [False] * (length - 1) + [True]
        assert table.column("next.truncated").to_pylist()[-1] == want["truncated"]
        assert table.column("frame_index").to_pylist() == list(range(length))
        assert table.column("episode_index").to_pylist() == [i] * length
        assert table.column("index").to_pylist() == list(range(first_index, first_index + length))
        ts = np.array(table.column("timestamp").to_pylist())
        assert np.allclose(ts, np.arange(length) * expected["control_period"], atol=1e-5)
        # pandas, as LeRobot's users load it.
        frame = table.to_pandas()
        assert frame["observation.state"].iloc[0].shape == (obs_n,)
        first_index += length
    assert info["total_frames"] == first_index


def main():
    expected = json.loads(Path(sys.argv[1]).read_text())
    for e in expected:
        check_set(e)
    print(f"pyarrow {pa.__version__}: {len(expected)} sets read and checked")


if __name__ == "__main__":
    main()
