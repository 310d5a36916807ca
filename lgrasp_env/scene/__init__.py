"""Scene construction: arena (table, lights, camera), object placement, and the compiled model."""
