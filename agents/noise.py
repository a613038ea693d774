"""Exploration noise for DDPG, in the normalised action space [-1, 1]: Ornstein-Uhlenbeck or Gaussian.

OU (Euler-Maruyama):  x <- x + theta * (mu - x) * dt + sigma * sqrt(dt) * N(0, 1), reset to mu each episode.
Its stationary law is N(mu, sigma^2 dt / (1 - (1 - theta dt)^2)), about sigma / sqrt(2 theta) for small dt
(0.365 for theta 0.15, sigma 0.2, dt 0.01); its correlation time is 1 / (theta dt) = 667 steps.
Each process owns its NumPy Generator, so its state (x and the generator) checkpoints exactly.
"""

from __future__ import annotations

import numpy as np


class OUNoise:
    def __init__(self, dim: int, rng: np.random.Generator, theta=0.15, sigma=0.2, dt=0.01, mu=0.0):
        self.theta, self.sigma, self.dt, self.mu = float(theta), float(sigma), float(dt), float(mu)
        self.rng = rng
        self.x = np.full((dim,), self.mu, np.float64)

    def reset(self) -> None:
        self.x[:] = self.mu

    def __call__(self) -> np.ndarray:
        self.x += self.theta * (self.mu - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * \
            self.rng.standard_normal(self.x.shape)
        return self.x.astype(np.float32)

    def stationary_std(self) -> float:
        a = 1.0 - self.theta * self.dt
        return float(self.sigma * np.sqrt(self.dt / (1.0 - a * a)))

    def state_dict(self) -> dict:
        return {"x": self.x.tolist(), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, d) -> None:
        self.x = np.asarray(d["x"], np.float64)
        self.rng.bit_generator.state = d["rng"]


class GaussianNoise:
    def __init__(self, dim: int, rng: np.random.Generator, sigma=0.1):
        self.dim, self.sigma, self.rng = dim, float(sigma), rng

    def reset(self) -> None:
        pass

    def __call__(self) -> np.ndarray:
        return (self.sigma * self.rng.standard_normal(self.dim)).astype(np.float32)

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, d) -> None:
        self.rng.bit_generator.state = d["rng"]


def make_noise(cfg, dim: int, rng: np.random.Generator):
    if cfg.noise == "ou":
        return OUNoise(dim, rng, cfg.ou_theta, cfg.ou_sigma, cfg.ou_dt)
    if cfg.noise == "gaussian":
        return GaussianNoise(dim, rng, cfg.gaussian_sigma)
    raise ValueError(f"unknown noise {cfg.noise!r}; valid: ou, gaussian")
