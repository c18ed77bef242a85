"""Simulation: composition, the rollout loop, setups, episode jobs and where they run."""
