"""Simulated robots: URDF models, the pybullet arm wrapper and ground truth (evaluation only)."""
