"""What the env-check commands (``episode_timing``, ``procedural_timing``, ...) share."""
