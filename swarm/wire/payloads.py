"""Binary payloads of message bodies (float arrays and bit masks), and the error of the wire
layer: a payload that cannot be read makes its message one to drop."""

from __future__ import annotations

import numpy as np


class InvalidMessage(ValueError):
    """A message that must be dropped: malformed, out of range, or not matching its schema."""


_F64 = np.dtype("<f8")


def pack_array(a: np.ndarray) -> bytes:
    """Flatten to float64 little-endian bytes: compact, bit exact and platform independent."""
    return np.ascontiguousarray(a, dtype=_F64).tobytes()


def unpack_array(b: bytes, n: int | None = None) -> np.ndarray:
    """Inverse of :func:`pack_array`; ``n`` is the expected element count.

    Raises InvalidMessage on a length that is not a multiple of 8, a count other than ``n``,
    or non-finite values, so a bad payload cannot poison an average.
    """
    if not isinstance(b, bytes | bytearray | memoryview):
        raise InvalidMessage("array: expected bytes")
    if len(b) % 8:
        raise InvalidMessage("array: length not a multiple of 8")
    a = np.frombuffer(b, dtype=_F64)
    if n is not None and a.size != n:
        raise InvalidMessage(f"array: {a.size} values, expected {n}")
    if not np.isfinite(a).all():
        raise InvalidMessage("array: not finite")
    return a.astype(np.float64)  # native, writable copy


def pack_mask(a: np.ndarray) -> bytes:
    """Pack a boolean array into bits (MSB first, zero padded): 8x smaller than bytes."""
    return np.packbits(np.asarray(a, dtype=bool).ravel()).tobytes()


def unpack_mask(b: bytes, n: int) -> np.ndarray:
    """Inverse of :func:`pack_mask` for ``n`` bits; wrong length or set padding bits raise."""
    if not isinstance(b, bytes | bytearray | memoryview):
        raise InvalidMessage("mask: expected bytes")
    if n < 0 or len(b) != (n + 7) // 8:
        raise InvalidMessage("mask: wrong length")
    bits = np.unpackbits(np.frombuffer(b, dtype=np.uint8))
    if bits[n:].any():
        raise InvalidMessage("mask: padding bits set")
    return bits[:n].astype(bool)
