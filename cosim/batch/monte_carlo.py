"""Monte Carlo draws of a batch: common random numbers, one generator per (seed, key, draw).

Draw i of a key depends only on (seed, key, i), so every case and sweep point meets the same
waves (paired comparisons), adding a key leaves the other keys' draws unchanged, and raising
``runs`` keeps the draws already made. Distributions: ``uniform: [low, high]``, ``normal: [mean,
std]``, ``integers: [low, high]`` (high exclusive), ``choice: [v1, v2, ...]`` and ``phase:
{amplitude: L, omega: w}``, which gives the exosystem state of a wave component with a uniform
random phase eps, xi0 = [L cos eps, L w sin eps] (paper eq. 3-4: v = L cos(-w t + eps) with
G = [[0, 1], [-w^2, 0]]); lists of L and w give several components, concatenated.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

__all__ = ["draw_samples"]


def _key_words(key: str) -> list[int]:
    # A process-independent hash (Python's hash() is salted per process).
    digest = hashlib.sha256(key.encode()).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]


def _draw(spec: Mapping[str, Any], rng: np.random.Generator) -> Any:
    ((kind, args),) = spec.items()
    if kind == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if kind == "normal":
        return float(rng.normal(args[0], args[1]))
    if kind == "integers":
        return int(rng.integers(args[0], args[1]))
    if kind == "choice":
        return args[int(rng.integers(len(args)))]  # copied where it is set (keys.set_path)
    omega = np.atleast_1d(np.asarray(args["omega"], dtype=float))
    amplitude = np.broadcast_to(np.atleast_1d(np.asarray(args.get("amplitude", 1.0), dtype=float)), omega.shape)
    eps = rng.uniform(0.0, 2.0 * math.pi, size=omega.size)
    return [float(v) for L, w, e in zip(amplitude, omega, eps) for v in (L * math.cos(e), L * w * math.sin(e))]


def draw_samples(monte_carlo: Mapping[str, Any]) -> Iterator[dict[str, Any]]:
    """The Monte Carlo draws, one mapping of dotted key -> value per run, made as they are asked for.

    Draw i of a key comes from a generator seeded with (seed, hash of the key, i), so it
    depends on nothing else in the batch.
    """
    seed = int(monte_carlo["seed"])
    draws = monte_carlo["draw"]
    words = {key: _key_words(key) for key in draws}
    for i in range(int(monte_carlo["runs"])):
        yield {key: _draw(spec, np.random.default_rng([seed, *words[key], i])) for key, spec in draws.items()}
