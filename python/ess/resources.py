"""Where the bundled configuration lives: inside the installed package, or in the checkout."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def config_path(*parts: str) -> Path:
    """A file under config/ (e.g. config_path("worlds", "factory_hall.csv"))."""
    for root in (_PACKAGE / "config", _PACKAGE.parents[1] / "config"):
        if root.is_dir():
            return root.joinpath(*parts)
    raise FileNotFoundError("the bundled config/ folder is missing from the installation")
