"""The analysis: the harness's reasoning over a run's typed results (what the answer depends on, the decisions,
the answer and its steps across runs). No GL, no pages: the harness calls it, the pages read it."""
