"""Peer IK libraries set up on ikviewer's skeletons for the benchmarks (not in the package)."""
