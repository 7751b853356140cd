"""Studies: parameter sweeps over benchmark trials, each with its own table and figure."""
