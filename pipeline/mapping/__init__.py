"""State-space maps that carry a controller from one body to another (thesis ch. 3)."""
