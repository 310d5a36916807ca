"""Measurements of the grasp models: training throughput."""
