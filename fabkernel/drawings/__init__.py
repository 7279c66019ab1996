"""Layer 6: drawings -- plots, flattening, nesting, DXF cut sheets."""
