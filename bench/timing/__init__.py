"""Timing and its statistics: frames interleaved in rounds (interleaved), the statistics of raw samples (stats), a
case's columns from its rounds (rounds), and the race that gives the open comparisons more rounds (racing)."""
from .interleaved import (MIN_ROUNDS, STOPS, Frame, Interleaved, PairTiming, TimingPlan, measure_interleaved,
                          measure_pair, relative_halfwidth)

__all__ = ["MIN_ROUNDS", "STOPS", "Frame", "Interleaved", "PairTiming", "TimingPlan", "measure_interleaved",
           "measure_pair", "relative_halfwidth"]
