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


MAX_BURST_T = 1_000_000
"""Iterations a Gilbert-Elliott chain is followed; a message beyond (only a hostile one can
be: inboxes refuse far-future iterations first) counts as in the good state."""


@dataclass(frozen=True)
class LossModel:
    """Drop each (src -> dst) message of a lossy kind, by three rules together.

    * **Independent:** with probability ``p``.
    * **Bursty (Gilbert-Elliott):** with ``burst = (enter, leave)``, each directed link is a
      two-state Markov chain over iterations, good at iteration 0; it turns bad with
      probability ``enter`` per iteration and good again with ``leave``.  In the bad state
      every message of a lossy kind is lost (in the good one, ``p`` applies).  Mean burst
      length 1/leave iterations; long-run share of bad iterations enter/(enter+leave).
    * **Outage:** with ``outage = (a, b, t0, t1)``, everything of a lossy kind between robots
      a and b, both ways, is lost for iterations t0 <= t < t1.

    By default only ``"consensus"`` (gossip) is lossy: the algorithm is built to tolerate a
    missing gossip edge, whereas state/samples/estimate loss would change what is being
    studied. Add kinds explicitly to make them lossy.  Every rule is a pure function of
    (seed, src, dst, kind, t, r), so both bodies lose the same messages.
    """

    p: float = 0.0
    seed: int = 0
    kinds: frozenset[str] = frozenset({"consensus"})
    burst: tuple[float, float] | None = None
    outage: tuple[int, int, int, int] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.p, bool) or not 0.0 <= self.p <= 1.0:  # also rejects NaN
            raise ValueError(f"loss probability must be in [0, 1], got {self.p!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError("seed must be an int")
        if not 0 <= self.seed < 2**63:
            raise ValueError(f"seed must be in 0..2^63-1, got {self.seed}")
        object.__setattr__(self, "kinds", frozenset(self.kinds))
        if self.burst is not None:
            burst = tuple(self.burst)
            if len(burst) != 2 or not all(
                isinstance(x, int | float) and not isinstance(x, bool) and 0.0 <= x <= 1.0
                for x in burst
            ):
                raise ValueError(f"burst must be (enter, leave), each in [0, 1], got {burst!r}")
            if burst[1] == 0.0:
                raise ValueError("burst: leave must be > 0 (a burst must be able to end)")
            object.__setattr__(self, "burst", (float(burst[0]), float(burst[1])))
        if self.outage is not None:
            out = tuple(self.outage)
            if (
                len(out) != 4
                or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in out)
                or out[0] == out[1]
                or out[2] >= out[3]
            ):
                raise ValueError(
                    f"outage must be (a, b, t0, t1): two robots a != b and iterations "
                    f"0 <= t0 < t1, got {out!r}"
                )
            object.__setattr__(self, "outage", out)
        object.__setattr__(self, "_chains", {})

    @property
    def active(self) -> bool:
        """Whether any message can be lost."""
        return self.p > 0.0 or self.burst is not None or self.outage is not None

    def to_dict(self) -> dict[str, Any]:
        """Plain data for a message or result.json: ``{"p", "seed", "kinds" (sorted)}``, and
        ``"burst"``/``"outage"`` when set."""
        d: dict[str, Any] = {"p": self.p, "seed": self.seed, "kinds": sorted(self.kinds)}
        if self.burst is not None:
            d["burst"] = list(self.burst)
        if self.outage is not None:
            d["outage"] = list(self.outage)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LossModel:
        """The inverse of :meth:`to_dict`; ValueError for anything that is not one."""
        if not isinstance(d, Mapping) or not {"p", "seed", "kinds"} <= set(d) <= _KEYS:
            raise ValueError("loss: expected the keys p, seed and kinds (and burst, outage)")
        p, kinds = d["p"], d["kinds"]
        if isinstance(p, bool) or not isinstance(p, (int, float)):
            raise ValueError("loss: p must be a number")
        if not isinstance(kinds, (list, tuple)) or not all(isinstance(k, str) for k in kinds):
            raise ValueError("loss: kinds must be a list of strings")
        extra = {}
        for key in ("burst", "outage"):
            if d.get(key) is not None:
                if not isinstance(d[key], (list, tuple)):
                    raise ValueError(f"loss: {key} must be a list")
                extra[key] = tuple(d[key])
        return cls(p=float(p), seed=d["seed"], kinds=frozenset(kinds), **extra)

    def _bad(self, src: int, dst: int, t: int) -> bool:
        """The Gilbert-Elliott state of link src -> dst at iteration t (True: bad)."""
        if self.burst is None or not 0 <= t <= MAX_BURST_T:
            return False
        enter, leave = self.burst
        chain: list[bool] = self._chains.setdefault((src, dst), [False])  # type: ignore[attr-defined]
        while len(chain) <= t:
            u = loss_hash(self.seed, src, dst, "gilbert-elliott", len(chain), 0) / _TWO64
            chain.append(u >= leave if chain[-1] else u < enter)
        return chain[t]

    def keep(self, src: int, dst: int, kind: str, t: int, r: int) -> bool:
        """True if ``dst`` receives ``src``'s message.

        The independent rule keeps it when ``H/2^64 >= p``, compared exactly (int vs the
        exactly representable ``p * 2^64``), so p=0 keeps everything and p=1 drops
        everything of the lossy kinds.
        """
        if kind not in self.kinds or not self.active:
            return True
        if self.outage is not None:
            a, b, t0, t1 = self.outage
            if {src, dst} == {a, b} and t0 <= t < t1:
                return False
        if self._bad(src, dst, t):
            return False
        return self.p == 0.0 or loss_hash(self.seed, src, dst, kind, t, r) >= self.p * _TWO64


_KEYS = frozenset({"p", "seed", "kinds", "burst", "outage"})
