"""Benchmarks (not tests): ``python -m bench`` prints one JSON object of figures, each measured
side by side with its baseline in the same process (these machines are noisy)."""
