"""Reading a user's YAML file with the one-line errors of the conventions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from ess.errors import InputError


def read_yaml(path, what: str) -> Any:
    """The document in `path`; InputError 'no such WHAT' or 'not a readable WHAT: ...'."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"no such {what}", path=path) from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"not a readable {what}: {' '.join(str(exc).split())}",
                         path=path) from None
