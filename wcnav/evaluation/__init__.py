"""What we learn: metrics and verdicts from ground truth and the agent's internals, plots, suites."""
