"""Graph configurations, the graph runner and the rsc command line."""
