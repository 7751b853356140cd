"""The receive path and the Transport seam: how a robot's messages leave and arrive.

``transport`` (the interface a brain talks through, and its counters) < ``loss`` (seeded
loss, the same in every body) < ``inbox`` (bounded queues) < ``endpoint`` (every received
message checked: sender, key, run, iteration window) < ``memory`` (the in-process bus)."""
