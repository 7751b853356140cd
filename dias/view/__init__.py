"""Seeing a run: its messages drawn in Foxglove's schemas, recorded, served live, replayed.

scene (what to show, from the messages) < draw (as foxglove.* messages) < stream (to the
sinks) < live (the WebSocket server and the page) < replay (``dias-view``).  The recorders
(dias.recorder over Zenoh, dias-sim in process) feed a stream; docs/viewing.md shows it.
"""
