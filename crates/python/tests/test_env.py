"""ipp.env.PlannerSelectionEnv: Gymnasium's checker, registration, and
episodes step for step equal to the Rust environment's (the fixture
crates/python/tests/fixtures/episodes.json, written by the Rust test
crates/experiment/tests/python_episodes.rs); ipp.datasets.load."""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import DATASET, EPISODES

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import ipp.datasets  # noqa: E402
import ipp.env  # noqa: E402
from ipp.env import PlannerSelectionEnv  # noqa: E402


def digest(obs):
    """The Rust test's digest: planes' then scalars' f32 bytes, little-endian."""
    planes = np.ascontiguousarray(obs["planes"], dtype="<f4").tobytes()
    scalars = np.ascontiguousarray(obs["scalars"], dtype="<f4").tobytes()
    return hashlib.sha256(planes + scalars).hexdigest()


@pytest.mark.parametrize("reward", ["hallucination", {"kind": "improvement", "lambda": 0.1}, "final"])
def test_check_env(reward):
    env = PlannerSelectionEnv(dataset=DATASET, reward=reward, extra_scalars=reward != "hallucination")
    check_env(env, skip_render_check=True)


def test_registered_with_gymnasium():
    env = gym.make(ipp.env.ENV_ID, dataset=str(DATASET), actions=(3, 2, 1))
    assert env.action_space.n == 3
    obs, info = env.reset(seed=1)
    assert obs["planes"].shape == (3, 32, 32) and obs["scalars"].shape == (1,)
    assert obs in env.observation_space


@pytest.mark.parametrize("case", json.loads(EPISODES.read_text())["episodes"], ids=lambda c: c["name"])
def test_episode_matches_rust(case):
    env = PlannerSelectionEnv(dataset=DATASET, split="train", actions=case["actions"],
                              reward=case["reward"], extra_scalars=case["extra_scalars"])
    obs, info = env.reset(seed=case["seed"])
    assert info["episode_seed"] == case["seed"]
    assert digest(obs) == case["reset_observation"]
    for want in case["steps"]:
        obs, reward, terminated, truncated, info = env.step(want["action"])
        assert reward == want["reward"]
        assert info["rmse"] == want["rmse"]
        assert info["distance"] == want["distance"]
        assert info["field"] == want["field"]
        assert terminated == want["terminated"] and not truncated
        assert digest(obs) == want["observation"]
    with pytest.raises(RuntimeError):
        env.step(0)


def test_the_belief_is_swappable():
    """Every belief steps; the learned one maps the test fields with a lower
    final RMSE than kriging on the same episodes (it has seen the room)."""
    finals = {}
    for belief in ("ordinary", {"kind": "drift", "components": 1}, "learned"):
        env = PlannerSelectionEnv(dataset=DATASET, split="test", belief=belief, split_kind="blocked")
        check_env(env, skip_render_check=True)
        total = 0.0
        for seed in range(5):
            env.reset(seed=seed)
            terminated = False
            while not terminated:
                _, _, terminated, _, info = env.step(0)
            total += info["rmse"]
        finals[str(belief)] = total / 5
    assert finals["learned"] < finals["ordinary"], finals


def test_seeding_is_reproducible():
    a, b = PlannerSelectionEnv(dataset=DATASET), PlannerSelectionEnv(dataset=DATASET)
    for env in (a, b):
        env.reset(seed=7)
    seeds = [[env.reset()[1]["episode_seed"] for _ in range(3)] for env in (a, b)]
    assert seeds[0] == seeds[1] and len(set(seeds[0])) == 3


def test_bad_settings_raise_value_error():
    with pytest.raises(ValueError, match="split"):
        PlannerSelectionEnv(dataset=DATASET, split="validation")
    with pytest.raises(ValueError, match="reward"):
        PlannerSelectionEnv(dataset=DATASET, reward={"kind": "improvement", "lamda": 1.0})
    with pytest.raises(ValueError, match="lambda"):
        PlannerSelectionEnv(dataset=DATASET, reward={"kind": "improvement", "lambda": -1.0})
    with pytest.raises(ValueError, match="actions"):
        PlannerSelectionEnv(dataset=DATASET, actions=(2, 2))
    with pytest.raises(ValueError, match="meta.json"):
        PlannerSelectionEnv(dataset=DATASET / "no-such-folder")
    env = PlannerSelectionEnv(dataset=DATASET)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(5)
    # Every bad count names itself; seeds outside [0, 2**64) are refused.
    for kwargs, name in [
        ({"budget": -1}, "budget = -1"),
        ({"budget": 2.5}, "budget = 2.5"),
        ({"budget": True}, "budget = True"),
        ({"seeds": [(1, 1), (-2, 2)]}, r"seeds\[1\]\[0\] = -2"),
        ({"seed": -3}, "seed = -3"),
    ]:
        with pytest.raises(ValueError, match=name):
            PlannerSelectionEnv(dataset=DATASET, **kwargs)
    for bad in (-1, 2**64, 1.5):
        with pytest.raises(ValueError, match="seed = "):
            env.reset(seed=bad)
    assert env.reset(seed=2**64 - 1)[1]["episode_seed"] == 2**64 - 1
    assert env.reset(seed=15.0)[1]["episode_seed"] == 15


def test_datasets_load():
    ds = ipp.datasets.load(DATASET)
    assert ds.temperature.shape == (240, 32, 32) and ds.humidity.shape == (240, 32, 32)
    assert ds.split == "random" and len(ds.train) == len(ds.test) == 120
    assert set(ds.train).isdisjoint(ds.test)
    assert ds.fields("test", kind="blocked").shape == (120, 32, 32)
    np.testing.assert_array_equal(ds.fields("train"), ds.temperature[ds.train])
    assert ds.sensors.shape[1] == 2
    with pytest.raises(ValueError, match="meta.json"):
        ipp.datasets.load(DATASET / "missing")


def test_the_shipped_dataset_is_found_from_any_folder(tmp_path, monkeypatch):
    """From a folder without datasets/, the default dataset (and the env on
    it) is found in the checkout the package was built from, or where
    IPP_DATASETS says; anything else names every place looked in."""
    import gymnasium as gym

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("IPP_DATASETS", raising=False)
    assert ipp.datasets.resolve() == Path(ipp._ipp.SOURCE_DATASETS) / "intel-lab"
    assert ipp.datasets.load().temperature.shape == (240, 32, 32)
    env = gym.make("ipp/PlannerSelection-v0")
    env.reset(seed=0)
    # IPP_DATASETS comes first: a copy of the dataset there is the one read.
    copy = tmp_path / "elsewhere" / "intel-lab"
    copy.mkdir(parents=True)
    for f in ("meta.json", "temperature.npy", "humidity.npy"):
        (copy / f).write_bytes((DATASET / f).read_bytes())
    monkeypatch.setenv("IPP_DATASETS", str(tmp_path / "elsewhere"))
    assert ipp.datasets.resolve("datasets/intel-lab") == copy
    with pytest.raises(ValueError, match="IPP_DATASETS"):
        ipp.datasets.resolve("datasets/no-such-dataset")
