"""arcos package."""
