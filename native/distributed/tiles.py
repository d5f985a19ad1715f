"""How one frame is cut into tasks for a cluster: tiles of sample indices and image rows.

Every sample value is a pure function of (seed, pixel, sample index) (the sampler indexes samples
globally), so a tile rendered anywhere holds exactly the values a one-machine render computes for
it. The tiling depends on the image size, the samples and `tasks` only, never on the workers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..settings import SettingsError

TILE_PATHS = 1 << 20            # camera paths per tile when `tasks` is 0 (about 1 s of PT here)
MAX_TASKS = 4096
CONNECT_TIMEOUT = 5.0           # s to reach the scheduler
WORKER_TIMEOUT = 30.0           # s to wait for a first worker
POLL = 0.2                      # s between two looks at the stop request while tiles render


class ClusterError(SettingsError):
    """The cluster named by the scheduler address cannot render; the message is meant for the user."""


@dataclass(frozen=True)
class Tile:
    """Sample indices [a, b) of image rows [row0, row1)."""
    a: int
    b: int
    row0: int
    row1: int


def plan(width: int, height: int, samples: int, tasks: int = 0) -> list:
    """Tiles covering samples 0..samples of every pixel, sample-major.

    tasks: how many tiles (0: about one per TILE_PATHS camera paths). Samples are split first
    (a tile over all rows ships the fewest bytes per path); when there are more tiles than
    samples, rows are split too.
    """
    if tasks <= 0:
        tasks = math.ceil(width * height * samples / TILE_PATHS)
    tasks = max(1, min(int(tasks), MAX_TASKS, samples * height))
    n_s = min(samples, tasks)
    n_r = min(height, math.ceil(tasks / n_s))
    s_edges = np.linspace(0, samples, n_s + 1).round().astype(int)
    r_edges = np.linspace(0, height, n_r + 1).round().astype(int)
    return [Tile(int(a), int(b), int(r0), int(r1)) for a, b in zip(s_edges[:-1], s_edges[1:])
            for r0, r1 in zip(r_edges[:-1], r_edges[1:])]

