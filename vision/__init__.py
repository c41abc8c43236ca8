"""Photo → table state, and the synthetic camera."""
