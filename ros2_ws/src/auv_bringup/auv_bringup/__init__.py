"""Missions, launcher, MCAP recorder, replay, figures and benchmarks."""
