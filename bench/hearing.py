"""What hearing every robot costs a robot in process: one broadcast filed by n - 1
receivers, and one robot's collect of the n - 1 messages of a kind, on the memory bus.

    python bench/hearing.py                  # 5, 10, 20, 50 and 100 robots
    python bench/hearing.py --robots 5,50 --rounds 200

Each round every robot publishes a state message (encoded once, checked once for all its
receivers, filed by each: swarm.link.memory) and then each robot collects the others'
through its patience, as a lockstep robot's phase does (agent.patience).  Prints, per team
size, the median over rounds of the time per publish (with its n - 1 filings) and per
collect, in microseconds, and what a lockstep iteration's three broadcast phases (state,
samples, sources) cost a robot: three of each.  bench/scaling.py measures the whole.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time

from scaling import positive, sizes_of

from agent.patience import Patience
from swarm.link.memory import MemoryBus
from swarm.wire.messages import STATE, Message


def per_robot(n: int, rounds: int) -> tuple[float, float]:
    """Median seconds per publish (with its filings) and per collect, ``n`` robots."""
    side = float(max(10, n))
    bus = MemoryBus(n, field_handler=lambda _: None, bounds=((0.0, side), (0.0, side)))
    ends = [bus.endpoint(i) for i in range(n)]
    waits = [Patience(end, budget=5.0, limit=3) for end in ends]
    publishes: list[float] = []
    collects: list[float] = []

    async def go() -> None:
        for t in range(rounds):
            started = time.perf_counter()
            for i, end in enumerate(ends):
                body = {"position": (0.1 * i % side, 1.0), "velocity": (0.0, 0.0), "mode": "warmup"}
                await end.publish(Message(STATE, i, t, body=body))
            publishes.append((time.perf_counter() - started) / n)
            started = time.perf_counter()
            for i, wait in enumerate(waits):
                got = await wait.collect(STATE, t, 0, ends[i].members(t), 5.0)
                assert len(got) == n - 1  # the premise: every robot heard every other
            collects.append((time.perf_counter() - started) / n)

    asyncio.run(go())
    warm = rounds // 10  # the first rounds fill the allocator's pools
    return statistics.median(publishes[warm:]), statistics.median(collects[warm:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument(
        "--robots", type=sizes_of, default="5,10,20,50,100", help="team sizes (%(default)s)"
    )
    ap.add_argument("--rounds", type=positive, default=100, help="rounds per size (%(default)s)")
    args = ap.parse_args()
    base = None
    print("robots  publish+filings (us)  collect (us)  3 phases a robot-iteration (ms)  ratio")
    for n in args.robots:
        pub, col = per_robot(n, args.rounds)
        phases = 3 * (pub + col) * 1e3
        base = base or phases
        print(f"{n:6d}  {pub * 1e6:20.1f}  {col * 1e6:12.1f}  {phases:31.3f}  x{phases / base:.2f}")


if __name__ == "__main__":
    main()
