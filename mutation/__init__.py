"""Mutation audit of the core modules with cosmic-ray (``python -m mutation``; see docs/testing.md)."""
