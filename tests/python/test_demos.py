"""readerlab.load_demos: demonstration sets written by `readerlab demos record`, read from Python."""

import json
import subprocess

import gymnasium
import numpy as np
import pyarrow.parquet as pq
import pytest

import readerlab
from conftest import ROOT


def _record(readerlab_bin, scenario, out, episodes, seed, source="scripted", sets=()):
    cmd = [str(readerlab_bin), "demos", "record", "--scenario", scenario, "--source", source,
           "--episodes", str(episodes), "--out", str(out), "--seed", str(seed)]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True, stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def reach_set(readerlab_bin, tmp_path_factory):
    out = tmp_path_factory.mktemp("demos") / "reach"
    _record(readerlab_bin, "scenarios/sequential_reach.toml", out, 3, 40)
    return out


def test_episodes_replay_exactly_in_the_python_environment(reach_set):
    episodes = readerlab.load_demos(reach_set)
    assert [e["episode_index"] for e in episodes] == [0, 1, 2]
    assert [e["seed"] for e in episodes] == [40, 41, 42]
    info = json.loads((reach_set / "meta" / "info.json").read_text())["readerlab"]
    env = gymnasium.make(readerlab.env_id(info["task"]))
    for e in episodes:
        obs, acts, rewards = e["observations"], e["actions"], e["rewards"]
        length = len(rewards)
        assert obs.dtype == np.float32 and obs.shape == (length + 1, 12)
        assert acts.dtype == np.float32 and acts.shape == (length, 2)
        assert rewards.dtype == np.float64
        first, _ = env.reset(seed=e["seed"])
        np.testing.assert_array_equal(obs[0], first)
        for t in range(length):
            o, r, terminated, truncated, step_info = env.step(acts[t])
            np.testing.assert_array_equal(obs[t + 1], o)
            assert r == rewards[t]
        assert (terminated, truncated) == (e["terminated"], e["truncated"])
        assert (step_info["success"], step_info["stage"]) == (e["success"], e["stage"])
    assert any(e["success"] for e in episodes)  # the scripted expert reaches the targets


def test_arrays_are_the_parquet_columns(reach_set):
    """Each episode is the rows its metadata row places in the shared data file (LeRobot v3.0)."""
    episodes = readerlab.load_demos(reach_set)
    table = pq.read_table(reach_set / "data" / "chunk-000" / "file-000.parquet")
    rows = pq.read_table(reach_set / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert len(rows) == len(episodes) == 3
    for episode, row in zip(episodes, rows):
        assert (row["data/chunk_index"], row["data/file_index"]) == (0, 0)
        assert row["seed"] == episode["seed"] and row["length"] == len(episode["rewards"])
        frames = table.slice(row["dataset_from_index"], row["dataset_to_index"] - row["dataset_from_index"])
        assert frames.column("episode_index").to_pylist() == [row["episode_index"]] * row["length"]
        state = np.array(frames.column("observation.state").to_pylist(), dtype=np.float32)
        following = np.array(frames.column("next.observation.state").to_pylist(), dtype=np.float32)
        np.testing.assert_array_equal(episode["observations"][:-1], state)
        np.testing.assert_array_equal(episode["observations"][1:], following)
        np.testing.assert_array_equal(episode["actions"], np.array(frames.column("action").to_pylist(), dtype=np.float32))
        np.testing.assert_array_equal(episode["rewards"], np.array(frames.column("next.reward").to_pylist()))


@pytest.mark.parametrize("name", ["sequential_reach", "po_mountain_car"])
def test_a_v2_1_set_loads_the_same_as_its_v3_0_conversion(readerlab_bin, tmp_path, name):
    """Sets in the older layout load unchanged, and equal their `demos convert` value for value."""
    fixture = ROOT / "tests" / "fixtures" / "lerobot-v2.1" / name
    old = readerlab.load_demos(fixture)
    out = tmp_path / "converted"
    subprocess.run([str(readerlab_bin), "demos", "convert", str(fixture), "--out", str(out)], cwd=ROOT, check=True, capture_output=True)
    new = readerlab.load_demos(out)
    assert len(old) == len(new) == {"sequential_reach": 3, "po_mountain_car": 2}[name]
    for a, b in zip(old, new):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], np.ndarray):
                assert a[key].dtype == b[key].dtype
                np.testing.assert_array_equal(a[key], b[key])
            else:
                assert a[key] == b[key], key


def test_a_truncated_mountain_car_set(readerlab_bin, tmp_path):
    out = tmp_path / "car"
    _record(readerlab_bin, "scenarios/po_mountain_car.toml", out, 2, 7, source="suboptimal", sets=["task.time_limit=30"])
    episodes = readerlab.load_demos(out)
    assert len(episodes) == 2
    for e in episodes:
        assert e["truncated"] and not e["terminated"] and len(e["rewards"]) == 30
        assert e["observations"].shape == (31, 1)


def test_bad_sets(reach_set, tmp_path):
    with pytest.raises(FileNotFoundError, match="no such demonstration set"):
        readerlab.load_demos(tmp_path / "missing")
    with pytest.raises(ValueError, match=r"has 3 episodes, but 5 were asked for"):
        readerlab.load_demos(reach_set, count=5)
    broken = tmp_path / "broken"
    (broken / "meta").mkdir(parents=True)
    (broken / "meta" / "info.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"broken/meta/info.json: not a readerlab demonstration set's info"):
        readerlab.load_demos(broken)
