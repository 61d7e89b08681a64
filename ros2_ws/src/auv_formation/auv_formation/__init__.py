"""Lossy channel, potentials and consensus (paper eq. 40); formation and channel nodes."""
