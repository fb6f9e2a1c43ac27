"""Data first: metrics, the paper's published tables, and table rendering."""
