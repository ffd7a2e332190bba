"""End-to-end pipelines: the demo and reconstruction from photos."""
