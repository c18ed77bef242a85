"""Humanoid robot collaborator (Unitree G1 upper body) as a device placed in the world."""
