"""The error type of the harness."""


class BenchError(ValueError):
    """Bad input to the harness (arguments, pictures, results files, baselines); the message says the fix."""
