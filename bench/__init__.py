"""shadebench harness: the sweep, timing, statistics, metrics, results store, gates and the CLI."""
