r"""One seed, independent random streams: one per role of a run.

A run draws random numbers for several unrelated purposes: the networks' initial weights, the
target-policy noise of eq. 8-9, the replay sampler of eq. 12, the exploration noise of eq. 1, the
random warm-up actions, and the reset states of its training and evaluation episodes. Each role gets
its own generator, so that changing one (say, the exploration noise) leaves the others' draws alone.

Seeding them ``seed + k`` would make roles of *different* runs share streams (the replay sampler of
seed 3 would be the warm-up stream of seed 2 ...), and the seeds of a reproduction would not be
independent. Instead every stream is a child of `numpy.random.SeedSequence`: the child
``spawn_key = (role,)`` of the entropy ``seed``. Distinct (seed, role) pairs give streams that are
independent for every practical purpose, and the same pair always gives the same stream.
"""

from __future__ import annotations

import numpy as np
import torch

#: every role that draws random numbers; the position is the role's spawn key
ROLES = ("networks", "target_noise", "replay", "exploration", "warmup", "episodes", "evaluation")


def seed_sequence(seed: int, role: str, *index: int) -> np.random.SeedSequence:
    """The seed sequence of one role of run ``seed`` (and, for ``episodes``, of one episode)."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    return np.random.SeedSequence(seed, spawn_key=(ROLES.index(role), *index))


def numpy_generator(seed: int, role: str) -> np.random.Generator:
    """A numpy generator for one role of run ``seed``."""
    return np.random.default_rng(seed_sequence(seed, role))


def torch_generator(seed: int, role: str) -> torch.Generator:
    """A torch (CPU) generator for one role of run ``seed``, seeded with 64 bits of its sequence."""
    state = seed_sequence(seed, role).generate_state(1, np.uint64)[0]
    return torch.Generator().manual_seed(int(state))


def episode_seed(seed: int, role: str, episode: int) -> int:
    """The reset seed of ``episode`` for ``role`` "episodes" (training) or "evaluation"."""
    return int(seed_sequence(seed, role, episode).generate_state(1)[0])
