"""``dias-bench``: Table I and Fig. 2 of the paper, for any algorithms, sets and trials.

Every finished trial is appended to ``OUT/trials.jsonl`` at once, under a key of its
inputs, so that an interrupted or extended benchmark reruns only what is missing; the
table, the per-trial iterations and the figure are then made from every line whose key
the current inputs ask for. The modules, each importing only those before it:
``authors`` (their names for ours), ``tasks`` (the command's inputs as keyed trials),
``store`` (trials.jsonl), ``runner`` (the worker pool), ``table`` and ``figure`` (the
outputs), ``cli`` (the command).
"""
