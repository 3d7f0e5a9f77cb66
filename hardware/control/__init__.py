"""The universal controller runtime (architecture §2) and parametric reference signals."""
