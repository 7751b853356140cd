"""Deterministic, receiver-side message loss.

Whether a message is lost is a pure function of (seed, src, dst, kind, t, r), not a random
draw at arrival time: runs are reproducible regardless of task scheduling, arrival order or
threads, and the Zenoh transport applies the identical rule to what it receives.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

_MASK64 = 2**64 - 1
_TWO64 = 2.0**64


def loss_hash(seed: int, src: int, dst: int, kind: str, t: int, r: int) -> int:
    """Stable 64-bit hash: blake2b(digest_size=8) of ``<Qqqqq`` (seed mod 2^64, src, dst, t, r)
    followed by the UTF-8 kind, read as a little-endian unsigned int.

    Python's ``hash()`` is salted per process, so it cannot be used here.
    """
    key = struct.pack("<Qqqqq", seed & _MASK64, src, dst, t, r) + kind.encode()
    return int.from_bytes(hashlib.blake2b(key, digest_size=8).digest(), "little")


@dataclass(frozen=True)
class LossModel:
    """Drop each (src -> dst) message of a lossy kind with probability ``p``.

    By default only ``"consensus"`` (gossip) is lossy: the algorithm is built to tolerate a
    missing gossip edge, whereas state/samples/estimate loss would change what is being
    studied. Add kinds explicitly to make them lossy.
    """

    p: float = 0.0
    seed: int = 0
    kinds: frozenset[str] = frozenset({"consensus"})

    def __post_init__(self) -> None:
        if isinstance(self.p, bool) or not 0.0 <= self.p <= 1.0:  # also rejects NaN
            raise ValueError(f"loss probability must be in [0, 1], got {self.p!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError("seed must be an int")
        if not 0 <= self.seed < 2**63:
            raise ValueError(f"seed must be in 0..2^63-1, got {self.seed}")
        object.__setattr__(self, "kinds", frozenset(self.kinds))

    def to_dict(self) -> dict[str, Any]:
        """Plain data for a message or result.json: ``{"p", "seed", "kinds" (sorted)}``."""
        return {"p": self.p, "seed": self.seed, "kinds": sorted(self.kinds)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LossModel:
        """The inverse of :meth:`to_dict`; ValueError for anything that is not one."""
        if not isinstance(d, Mapping) or set(d) != {"p", "seed", "kinds"}:
            raise ValueError("loss: expected exactly the keys p, seed and kinds")
        p, kinds = d["p"], d["kinds"]
        if isinstance(p, bool) or not isinstance(p, (int, float)):
            raise ValueError("loss: p must be a number")
        if not isinstance(kinds, (list, tuple)) or not all(isinstance(k, str) for k in kinds):
            raise ValueError("loss: kinds must be a list of strings")
        return cls(p=float(p), seed=d["seed"], kinds=frozenset(kinds))

    def keep(self, src: int, dst: int, kind: str, t: int, r: int) -> bool:
        """True if ``dst`` receives ``src``'s message: ``H/2^64 >= p``.

        The comparison is exact (int vs the exactly representable ``p * 2^64``), so p=0
        keeps everything and p=1 drops everything of the lossy kinds.
        """
        if self.p == 0.0 or kind not in self.kinds:
            return True
        return loss_hash(self.seed, src, dst, kind, t, r) >= self.p * _TWO64
