"""Pictures of a take: the 2-D skeleton preview video."""
