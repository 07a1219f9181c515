"""Frequency-domain analysis of LADRC loops on python-control LTI objects (loops, margins, noise gains, figures)."""

__all__: list[str] = []
