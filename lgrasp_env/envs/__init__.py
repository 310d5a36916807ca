"""Gymnasium environments of the suite."""
