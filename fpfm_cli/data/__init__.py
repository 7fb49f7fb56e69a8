"""Reference data: the paper's own published values."""
