"""Theorem 1 in numbers: robot bounds, certificates and the Lyapunov monitor."""
