"""Experiments whose result was not adopted, kept to re-run their tables (docs/tools.md)."""
