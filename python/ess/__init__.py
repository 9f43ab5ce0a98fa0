"""ESS — Exploration by Static Scans."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ess")  # pyproject.toml holds the one version number
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+source"
