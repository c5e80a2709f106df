"""Simulated RGB-D episodes with ground truth (block tasks, a MuJoCo mug), to measure perception."""
