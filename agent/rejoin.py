"""Rejoining a running swarm: a robot restarted with its old id (``dias-agent --rejoin``).

The swarm runs in lockstep, so a robot cannot just turn up: its peers would wait for its
messages in the middle of an iteration it never started.  Instead it

1. asks the field where it is (``locate``: where it last sensed, as a real robot's
   localisation would tell it) and how far the swarm has got (iteration t);
2. announces ``join`` for iteration T = t + :data:`JOIN_LEAD`, which each peer counts it
   in from (:meth:`swarm.link.endpoint.Endpoint.members`): nobody waits for it before T;
3. waits for its peers' state messages of T - 1, so that it starts T in step with them.

From T on it is an ordinary member: it takes a Voronoi cell, its peers hand it their
samples in that cell afresh, and it learns the declared sources from their messages.
What its earlier life had gathered alone is gone with it.
"""

from __future__ import annotations

from swarm.link.transport import FieldUnavailable, SwarmIncomplete, Transport
from swarm.wire.geometry import Point
from swarm.wire.messages import JOIN, LOCATE, STATE, Message

JOIN_LEAD = 5
"""Iterations between the swarm's latest one and the one a robot joins at: its join message
must reach every peer before they start iteration T.  A fast run does about 30 iterations a
second over Zenoh on one machine, so this leaves over 100 ms for a message that takes a
millisecond; the rejoining robot idles as long."""


async def rejoin(
    transport: Transport, robot_id: int, request_timeout: float, wait: float
) -> tuple[int, Point]:
    """Join the running swarm; returns the iteration to start at and where the robot is.

    ``request_timeout`` bounds the locate request, ``wait`` the wait for the peers to reach
    T - 1.  :class:`FieldUnavailable` if the field does not answer, :class:`SwarmIncomplete`
    if no peer reaches T - 1 (the run is over, or nobody is left)."""
    reply = await transport.request(Message(LOCATE, robot_id, 0), request_timeout)
    if reply is None:
        raise FieldUnavailable(f"robot {robot_id}: the field did not answer 'locate'")
    start = reply.body["t"] + JOIN_LEAD
    transport.resume_at(start)
    await transport.publish(Message(JOIN, robot_id, start))
    peers = transport.members(start - 1) - {robot_id}
    heard = await transport.collect(STATE, start - 1, 0, peers, wait)
    if not heard:
        raise SwarmIncomplete(
            f"robot {robot_id}: no peer reached iteration {start} within {wait:g} s "
            f"(is the run over?)"
        )
    return start, reply.body["position"]
