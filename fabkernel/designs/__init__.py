"""Layer 5: designs compose parts into a Model from a project."""
