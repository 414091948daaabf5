"""Case studies, and the comparison of the method with its baselines."""
