"""Collaboration tasks: the human and a robot hold or carry an object together."""
