"""The seeds of a learning run's episodes: one base seed, independent streams per use."""

from __future__ import annotations

import numpy as np

_STREAMS = {"training": 0, "evaluation": 1, "exploration": 2, "heldout": 3}


def episode_seed(
    base_seed: int, update_index: int, episode_index: int, stream: str = "training"
) -> int:
    """Seed of episode ``episode_index`` (0-based) of update ``update_index`` (1-based), in
    [0, 2^31); independent streams for the training and evaluation episodes' disturbance and
    for the controller's exploration noise (``stream``)."""
    words = [int(base_seed), int(update_index), int(episode_index), _STREAMS[stream]]
    return int(np.random.SeedSequence(words).generate_state(1)[0] & 0x7FFFFFFF)


__all__ = ["episode_seed"]
