"""Checkpoint, replay and noise state round trips (no training)."""

import errno
import json
import os

import jax
import numpy as np
import pytest

from agents import checkpoint, ddpg
from agents.config import make_config
from agents.noise import GaussianNoise, OUNoise
from agents.replay import Replay

hp_of = ddpg.DDPGHyperparams.from_config  # a Config's learner settings

CFG = make_config("paper", suite="dm_control", domain="cartpole", task="balance", actor_hidden=(8, 4),
                  critic_hidden=(8, 4))


def test_state_round_trip_and_atomic_swap(tmp_path):
    state = ddpg.init(jax.random.PRNGKey(0), 3, 2, hp_of(CFG))
    for i in range(3):
        checkpoint.write(tmp_path, "latest", {"agent": checkpoint.tree_to_arrays(state, "s")}, {"i": i})
    arrays, meta = checkpoint.read(tmp_path, "latest")
    assert meta["i"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == [".latest-000002", "latest"]  # old ones removed
    back = checkpoint.arrays_to_tree(arrays["agent"], state, "s")
    for a, b in zip(jax.tree_util.tree_leaves(back), jax.tree_util.tree_leaves(state), strict=True):
        assert np.array_equal(a, b)
    other = ddpg.init(jax.random.PRNGKey(0), 4, 2, hp_of(CFG))  # another task's observation size
    with pytest.raises(checkpoint.CheckpointError, match="another task"):
        checkpoint.arrays_to_tree(arrays["agent"], other, "s")


def test_missing_and_corrupt(tmp_path):
    with pytest.raises(checkpoint.CheckpointError, match="no checkpoint"):
        checkpoint.read(tmp_path, "latest")
    checkpoint.write(tmp_path, "best", {"a": {"x": np.arange(5.0)}}, {})
    (tmp_path / "best" / "meta.json").write_text("{not json")
    with pytest.raises(checkpoint.CheckpointError, match="corrupt"):
        checkpoint.read(tmp_path, "best")
    checkpoint.write(tmp_path, "best", {"a": {"x": np.arange(5.0)}}, {})
    os.remove(tmp_path / "best" / "a.npz")
    with pytest.raises(checkpoint.CheckpointError, match="missing"):
        checkpoint.read(tmp_path, "best")


def test_replay_ring_and_round_trip():
    r = Replay(4, 2, 1)
    for i in range(6):
        r.add([i, i], [i / 10], i, 1.0, [i + 1, i + 1])
    assert r.size == 4 and r.pos == 2
    assert sorted(r.reward.tolist()) == [2.0, 3.0, 4.0, 5.0]
    b = r.sample(np.random.default_rng(0), 8, 3)
    assert b["obs"].shape == (3, 8, 2) and b["obs"].dtype == np.float32
    np.testing.assert_array_equal(b["next_obs"], b["obs"] + 1)  # rows stay aligned
    r2 = Replay(4, 2, 1)
    r2.load_state_dict(r.state_dict())
    for f in ("obs", "action", "reward", "discount", "next_obs"):
        np.testing.assert_array_equal(getattr(r2, f), getattr(r, f))
    assert (r2.size, r2.pos) == (4, 2)
    with pytest.raises(ValueError, match="capacity"):
        Replay(5, 2, 1).load_state_dict(r.state_dict())


@pytest.mark.parametrize("cls", [OUNoise, GaussianNoise])
def test_noise_state_round_trip(cls):
    a = cls(2, np.random.default_rng(3))
    for _ in range(5):
        a()
    b = cls(2, np.random.default_rng(99))
    b.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(np.stack([a() for _ in range(5)]), np.stack([b() for _ in range(5)]))


def test_meta_json_is_covered_by_its_digest_and_legacy_checkpoints_still_load(tmp_path):
    checkpoint.write(tmp_path, "latest", {"a": {"x": np.arange(3.0)}}, {"metrics_offset": 120})
    meta_path = tmp_path / "latest" / checkpoint.META
    meta = json.loads(meta_path.read_text())
    assert meta["format"] == checkpoint.FORMAT and (tmp_path / "latest" / checkpoint.META_DIGEST).exists()
    meta_path.write_text(json.dumps({**meta, "metrics_offset": 0}, indent=1, sort_keys=True))  # valid JSON, edited
    with pytest.raises(checkpoint.CheckpointError, match=r"meta\.json does not match its SHA-256 digest"):
        checkpoint.read(tmp_path, "latest")
    os.remove(tmp_path / "latest" / checkpoint.META_DIGEST)  # the digest removed, "format" still there
    with pytest.raises(checkpoint.CheckpointError, match=r"meta\.json\.sha256 is missing"):
        checkpoint.read(tmp_path, "latest")
    del meta["format"]  # as written before the digest existed: accepted
    meta_path.write_text(json.dumps(meta, indent=1, sort_keys=True))
    arrays, back = checkpoint.read(tmp_path, "latest")
    assert back["metrics_offset"] == 120 and np.array_equal(arrays["a"]["x"], np.arange(3.0))


def test_a_failed_write_leaves_the_previous_checkpoint_and_no_leftovers(tmp_path, monkeypatch):
    checkpoint.write(tmp_path, "latest", {"a": {"x": np.arange(3.0)}}, {"i": 0})
    real = checkpoint._write_synced

    def full_disk(path, data):
        if path.name == checkpoint.META_DIGEST:  # the last file: everything else was written
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(path, data)

    monkeypatch.setattr(checkpoint, "_write_synced", full_disk)
    with pytest.raises(checkpoint.CheckpointWriteError, match=r"No space left on device .*previous latest/ is intact"):
        checkpoint.write(tmp_path, "latest", {"a": {"x": np.arange(4.0)}}, {"i": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == [".latest-000000", "latest"]
    arrays, meta = checkpoint.read(tmp_path, "latest")
    assert meta["i"] == 0 and np.array_equal(arrays["a"]["x"], np.arange(3.0))
