#!/usr/bin/env python3
"""Read readerlab demonstration sets with pyarrow and pandas, as a LeRobot / pandas user would, and
check them against LeRobot's v3.0 layout (docs/notes/lerobot-v3.0-format.md) and against what the
Rust side wrote (tests/demos_dataset.rs writes the expectation file).

Usage: check_dataset.py EXPECTED.json   (a list of {dir, observation_names, action_names,
control_period, episodes: [{observations (L+1 rows), actions, rewards, truncated, terminated,
success, stage}]})
"""
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

COLUMNS = [
    "observation.state", "action", "next.reward", "next.done", "next.truncated",
    "next.observation.state", "timestamp", "frame_index", "episode_index", "index", "task_index",
]
# meta/info.json's keys in v3.0, in the order LeRobotDataset.create writes them (the note, section 2).
INFO_KEYS = [
    "codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks", "chunks_size",
    "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits", "data_path", "video_path", "features",
]
STATS = ["min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"]
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
# LeRobot's episode columns (section 3) and readerlab's own, with their arrow types.
EPISODE_COLUMNS = {
    "episode_index": pa.int64(), "tasks": pa.list_(pa.string()), "length": pa.int64(),
    "data/chunk_index": pa.int64(), "data/file_index": pa.int64(),
    "dataset_from_index": pa.int64(), "dataset_to_index": pa.int64(),
    "meta/episodes/chunk_index": pa.int64(), "meta/episodes/file_index": pa.int64(),
    "return": pa.float64(), "success": pa.bool_(), "stage": pa.int64(),
    "terminated": pa.bool_(), "truncated": pa.bool_(), "seed": pa.uint64(),
}


def fail(where, message):
    raise AssertionError(f"{where}: {message}")


def check_info(root, info, expected):
    where = root / "meta/info.json"
    keys = [k for k in info if k != "readerlab"]
    if keys != INFO_KEYS:
        fail(where, f"keys {keys}, expected LeRobot v3.0's {INFO_KEYS} (and readerlab)")
    if info["codebase_version"] != "v3.0":
        fail(where, info["codebase_version"])
    for key in ["total_episodes", "total_frames", "total_tasks", "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "fps"]:
        if not isinstance(info[key], int):
            fail(where, f"{key} is {info[key]!r}, expected an int as LeRobot writes it")
    if info["video_path"] is not None:
        fail(where, "video_path should be null: there are no videos")
    if info["data_path"] != "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet":
        fail(where, info["data_path"])
    if info["splits"] != {"train": f"0:{info['total_episodes']}"}:
        fail(where, info["splits"])
    if list(info["features"]) != COLUMNS:
        fail(where, f"features {list(info['features'])}, expected them in the order of the data columns")
    for name, feature in info["features"].items():
        if set(feature) != {"dtype", "shape", "names"} or "/" in name:
            fail(where, f"feature {name}: {feature}")
    obs_n, act_n = len(expected["observation_names"]), len(expected["action_names"])
    assert info["features"]["observation.state"]["shape"] == [obs_n]
    assert info["features"]["observation.state"]["names"] == expected["observation_names"]
    assert info["features"]["action"]["names"] == expected["action_names"]
    assert info["total_episodes"] == len(expected["episodes"])


def check_set(expected):
    root = Path(expected["dir"])
    info = json.loads((root / "meta" / "info.json").read_text())
    check_info(root, info, expected)
    features = info["features"]
    obs_n, act_n = len(expected["observation_names"]), len(expected["action_names"])
    episodes = expected["episodes"]

    # data/: every file in path order, as LeRobot's load_nested_dataset concatenates them.
    paths = sorted((root / "data").glob("*/*.parquet"))
    assert paths, f"{root}: no data files"
    tables, file_of_row, row_groups = [], [], []
    for path in paths:
        table = pq.read_table(path)
        if table.column_names != COLUMNS:
            fail(path, table.column_names)
        schema = table.schema
        # A feature of shape [1] is a scalar column, as LeRobot stores it (datasets.Value).
        vector = lambda n: pa.float32() if n == 1 else pa.list_(pa.float32(), n)  # noqa: E731
        types = {
            "observation.state": vector(obs_n), "next.observation.state": vector(obs_n),
            "action": vector(act_n), "next.reward": pa.float64(), "next.done": pa.bool_(),
            "next.truncated": pa.bool_(), "timestamp": pa.float32(),
            "frame_index": pa.int64(), "episode_index": pa.int64(), "index": pa.int64(), "task_index": pa.int64(),
        }
        for name, want in types.items():
            if schema.field(name).type != want:
                fail(path, f"{name} is {schema.field(name).type}, expected {want}")
        chunk, file = int(path.parent.name.split("-")[1]), int(path.stem.split("-")[1])
        file_of_row += [(chunk, file)] * table.num_rows
        metadata = pq.ParquetFile(path).metadata
        row_groups += [metadata.row_group(i).num_rows for i in range(metadata.num_row_groups)]
        tables.append(table)
    data = pa.concat_tables(tables)
    total = info["total_frames"]
    if data.num_rows != total:
        fail(root / "data", f"{data.num_rows} rows, info.json counts {total}")
    if data.column("index").to_pylist() != list(range(total)):
        fail(root / "data", "index is not 0..total_frames-1 in file order")
    if row_groups != [len(e["rewards"]) for e in episodes]:
        fail(root / "data", f"row groups of {row_groups} rows, expected one per episode")

    # meta/episodes/: one row per episode, in order.
    epaths = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    rows = pa.concat_tables([pq.read_table(p) for p in epaths])
    for name, want in EPISODE_COLUMNS.items():
        if rows.schema.field(name).type != want:
            fail(epaths[0], f"{name} is {rows.schema.field(name).type}, expected {want}")
    if rows.column("episode_index").to_pylist() != list(range(len(episodes))):
        fail(epaths[0], "episode_index is not the row number")
    meta_at = []
    for p in epaths:
        n = pq.ParquetFile(p).metadata.num_rows
        meta_at += [(int(p.parent.name.split("-")[1]), int(p.stem.split("-")[1]))] * n
    first = 0
    stats_columns = [c for c in rows.column_names if c.startswith("stats/")]
    want_stats = [f"stats/{f}/{s}" for f in features for s in STATS]
    if sorted(stats_columns) != sorted(want_stats):
        fail(epaths[0], f"stats columns {sorted(set(want_stats) ^ set(stats_columns))} differ from every feature x {STATS}")
    r = rows.to_pylist()
    for i, want in enumerate(episodes):
        row, length = r[i], len(want["rewards"])
        where = f"{epaths[0].parent.parent} episode {i}"
        if (row["length"], row["dataset_from_index"], row["dataset_to_index"]) != (length, first, first + length):
            fail(where, f"length {row['length']}, from {row['dataset_from_index']}, to {row['dataset_to_index']}; expected {length}, {first}, {first + length}")
        # Episodes whole in one data file, the one the row names.
        files = set(file_of_row[first:first + length])
        if files != {(row["data/chunk_index"], row["data/file_index"])}:
            fail(where, f"frames in files {files}, the row says {(row['data/chunk_index'], row['data/file_index'])}")
        if (row["meta/episodes/chunk_index"], row["meta/episodes/file_index"]) != meta_at[i]:
            fail(where, "meta/episodes/* do not name the row's own file")
        assert row["tasks"] and all(isinstance(t, str) for t in row["tasks"])
        assert (row["truncated"], row["terminated"], row["success"], row["stage"]) == (want["truncated"], want["terminated"], want["success"], want["stage"]), where
        assert abs(row["return"] - sum(want["rewards"])) <= 1e-9 * max(1.0, abs(row["return"])), where

        # The frames, value for value.
        t = data.slice(first, length)
        obs = np.array(t.column("observation.state").to_pylist(), dtype=np.float32).reshape(length, obs_n)
        next_obs = np.array(t.column("next.observation.state").to_pylist(), dtype=np.float32).reshape(length, obs_n)
        want_obs = np.array(want["observations"], dtype=np.float32)
        assert obs.shape == (length, obs_n), obs.shape
        assert np.array_equal(obs, want_obs[:-1]) and np.array_equal(next_obs, want_obs[1:]), f"{where}: observations"
        acts = np.array(t.column("action").to_pylist(), dtype=np.float32).reshape(length, act_n)
        assert np.array_equal(acts, np.array(want["actions"], dtype=np.float32).reshape(length, act_n)), f"{where}: actions"
        assert t.column("next.reward").to_pylist() == want["rewards"], f"{where}: rewards"
        assert t.column("next.done").to_pylist() == [False] * (length - 1) + [True]
        assert t.column("next.truncated").to_pylist()[-1] == want["truncated"]
        assert t.column("frame_index").to_pylist() == list(range(length))
        assert t.column("episode_index").to_pylist() == [i] * length
        assert t.column("task_index").to_pylist() == [0] * length
        ts = np.array(t.column("timestamp").to_pylist())
        assert np.allclose(ts, np.arange(length) * expected["control_period"], atol=1e-5)

        # Its statistics, against numpy's.
        for name, feature in features.items():
            values = np.array(t.column(name).to_pylist(), dtype=np.float64).reshape(length, -1)
            dtype = feature["dtype"]
            for stat in STATS:
                got = row[f"stats/{name}/{stat}"]
                if len(got) != (1 if stat == "count" else feature["shape"][0]):
                    fail(where, f"stats/{name}/{stat} has {len(got)} values")
                field = rows.schema.field(f"stats/{name}/{stat}").type.value_type
                if stat in ("min", "max"):
                    want_field = {"float32": pa.float64(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}[dtype]
                elif stat == "count":
                    want_field = pa.int64()
                else:
                    want_field = pa.float64()
                if field != want_field:
                    fail(where, f"stats/{name}/{stat} is list<{field}>, expected list<{want_field}>")
            got = {s: np.array(row[f"stats/{name}/{s}"], dtype=np.float64) for s in STATS}
            assert np.allclose(got["min"], values.min(0)) and np.allclose(got["max"], values.max(0)), f"{where}: {name} min/max"
            assert np.allclose(got["mean"], values.mean(0)) and np.allclose(got["std"], values.std(0)), f"{where}: {name} mean/std"
            assert got["count"].tolist() == [length]
            for s, q in QUANTILES.items():
                assert np.allclose(got[s], np.quantile(values, q, axis=0)), f"{where}: {name} {s}"
        first += length

    # meta/tasks.parquet: the task is the pandas index, as LeRobot looks it up.
    tasks_path = root / "meta" / "tasks.parquet"
    if b"pandas" not in (pq.read_schema(tasks_path).metadata or {}):
        fail(tasks_path, "no pandas metadata: LeRobot would read the task as a row number")
    tasks = pd.read_parquet(tasks_path)
    assert list(tasks.columns) == ["task_index"], tasks.columns
    assert tasks["task_index"].tolist() == list(range(info["total_tasks"]))
    assert isinstance(tasks.iloc[0].name, str) and tasks.iloc[0].name in tasks.index
    assert tasks.loc[tasks.iloc[0].name].task_index == 0
    assert r[0]["tasks"] == [tasks.iloc[0].name]

    # meta/stats.json: every feature over the whole set.
    stats = json.loads((root / "meta" / "stats.json").read_text())
    if set(stats) != set(features):
        fail(root / "meta/stats.json", f"features {sorted(stats)}")
    for name, feature in features.items():
        entry = stats[name]
        if set(entry) != set(STATS):
            fail(root / "meta/stats.json", f"{name}: {list(entry)}")
        values = np.array(data.column(name).to_pylist(), dtype=np.float64).reshape(total, -1)
        assert entry["count"] == [total]
        assert np.allclose(entry["min"], values.min(0)) and np.allclose(entry["max"], values.max(0)), name
        assert np.allclose(entry["mean"], values.mean(0)) and np.allclose(entry["std"], values.std(0)), name
        if feature["dtype"] == "bool":
            assert all(isinstance(v, bool) for v in entry["min"] + entry["max"]), name
        if feature["dtype"] == "int64":
            assert all(isinstance(v, int) for v in entry["min"] + entry["max"]), name
        for s in QUANTILES:
            assert len(entry[s]) == feature["shape"][0]

    # pandas, as LeRobot's users load a data file.
    frame = pd.read_parquet(paths[0])
    assert np.shape(frame["observation.state"].iloc[0]) == ((obs_n,) if obs_n > 1 else ())


def main():
    expected = json.loads(Path(sys.argv[1]).read_text())
    for e in expected:
        check_set(e)
    print(f"pyarrow {pa.__version__}, pandas {pd.__version__}: {len(expected)} sets checked against LeRobot's v3.0 layout")


if __name__ == "__main__":
    main()
