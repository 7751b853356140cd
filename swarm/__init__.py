"""The swarm's plumbing, which knows nothing of DIAS: how robots' messages look, travel and
arrive, and how Zenoh carries them securely.

Sub-packages, each importing only those before it (tests/test_system/test_architecture.py):

``swarm.wire``
    the wire format: messages and their validation, the msgpack codec, key expressions,
    map geometry;
``swarm.link``
    the receive path and the Transport seam: the interface and its counters, the seeded
    loss model, the endpoint that checks every received message, the bounded inbox, and
    the in-process (memory) transport;
``swarm.net``
    Zenoh and its security: sessions, access rules, the PKI and ``dias-certs``, and a
    watcher for scripts;
``swarm.transports``
    the transports chosen by name (``--transport``), one file each: ``zenoh``.

Beside them, ``swarm.cliutil`` (one-line errors and exit codes for every command) and
``swarm.ports`` (free loopback ports for the launch scripts) serve every layer.
"""
