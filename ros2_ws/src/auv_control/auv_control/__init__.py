"""Sliding-mode tracking controller (paper eqs. 19-32) and its node."""
