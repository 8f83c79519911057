"""``omni-humanoid report``: the result pages, generated from stored run records."""
