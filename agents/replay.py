"""A NumPy float32 ring buffer of transitions, sized from the environment's specs, sampled with the run's RNG."""

from __future__ import annotations

import numpy as np

FIELDS = ("obs", "action", "reward", "discount", "next_obs")


class Replay:
    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        if capacity <= 0:
            raise ValueError(f"replay capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, act_dim), np.float32)
        self.reward = np.zeros((capacity,), np.float32)
        self.discount = np.zeros((capacity,), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.size = 0  # number of valid rows
        self.pos = 0  # next row to write

    def add(self, obs, action, reward, discount, next_obs) -> None:
        i = self.pos
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.discount[i] = discount
        self.next_obs[i] = next_obs
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, batch_size: int, n: int = 1) -> dict[str, np.ndarray]:
        """n batches at once, each array shaped (n, batch_size, ...), uniformly with replacement."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=(n, batch_size))
        return {f: getattr(self, f)[idx] for f in FIELDS}

    # ---- checkpointing: only the filled rows are saved ---------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        d = {f: getattr(self, f)[: self.size] for f in FIELDS}
        d["size_pos_capacity"] = np.array([self.size, self.pos, self.capacity], np.int64)
        return d

    def load_state_dict(self, d) -> None:
        size, pos, capacity = (int(v) for v in d["size_pos_capacity"])
        if capacity != self.capacity:
            raise ValueError(f"checkpoint replay capacity {capacity} != configured {self.capacity}")
        for f in FIELDS:
            arr = d[f]
            if arr.shape[1:] != getattr(self, f).shape[1:] or arr.shape[0] != size:
                raise ValueError(f"checkpoint replay field {f} has shape {arr.shape}, expected "
                                 f"({size}, *{getattr(self, f).shape[1:]})")
            getattr(self, f)[:size] = arr
        self.size, self.pos = size, pos
