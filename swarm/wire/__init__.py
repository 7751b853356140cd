"""The wire format: what a message is, how it is encoded and checked, and where it is
published (``messages`` < ``codec``, ``keys``; ``geometry`` for the map below them)."""
