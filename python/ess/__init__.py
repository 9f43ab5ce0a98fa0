"""ESS — Exploration by Static Scans."""

__version__ = "0.1.0"
