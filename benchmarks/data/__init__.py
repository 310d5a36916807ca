"""What the dataset commands share: ``scene_workers`` (scenes rendered in worker processes or
Ray actors, in index order)."""
