"""Wire layer of the swarm: messages, codec, loss model, transports and gossip consensus.

Knows nothing of the DIAS algorithm; agent/ builds on it, and the memory and Zenoh transports
implement the same :class:`~swarm.transport.Transport` interface.
"""

from swarm.codec import decode, encode
from swarm.consensus import average_consensus, metropolis_weights
from swarm.inbox import Inbox
from swarm.loss import LossModel
from swarm.memory import MemoryBus, MemoryTransport
from swarm.messages import (
    FIELD,
    SCHEMA_VERSION,
    SCHEMAS,
    FieldSpec,
    InvalidMessage,
    Message,
    pack_array,
    pack_mask,
    unpack_array,
    unpack_mask,
    validate,
)
from swarm.transport import Transport, TransportStats

__all__ = [
    "FIELD",
    "SCHEMAS",
    "SCHEMA_VERSION",
    "FieldSpec",
    "Inbox",
    "InvalidMessage",
    "LossModel",
    "MemoryBus",
    "MemoryTransport",
    "Message",
    "Transport",
    "TransportStats",
    "average_consensus",
    "decode",
    "encode",
    "metropolis_weights",
    "pack_array",
    "pack_mask",
    "unpack_array",
    "unpack_mask",
    "validate",
]
