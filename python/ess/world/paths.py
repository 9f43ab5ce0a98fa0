"""Paths named inside an input file stay inside the folders that file may use.

A layout's mesh templates must lie in the layout's folder; an SDF world's URIs (includes,
mesh `<uri>`s, `model.config` entries) in the world's folder or the model paths. The rule is
one: the path, with `..` and every symlink resolved, is one of those folders or lies below
one. So `/etc/passwd`, `../../x.obj`, `model://m/../../../x.dae` and a symlink inside the
folder that points outside are all refused, while an absolute path into the folder, or a
`..` that comes back into it, is accepted.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ess.errors import InputError


def _real(path: str | os.PathLike) -> Path | None:
    try:
        return Path(os.path.realpath(path))
    except (OSError, ValueError, RuntimeError):  # NUL bytes, symlink loops, too long
        return None


def inside(path: str | os.PathLike, roots: Sequence[str | os.PathLike]) -> bool:
    """True when `path` (resolved) is one of `roots` (resolved) or lies below one."""
    real = _real(path)
    if real is None:
        return False
    for root in roots:
        base = _real(root)
        if base is not None and (real == base or base in real.parents):
            return True
    return False


def confined(path: str | os.PathLike, roots: Sequence[str | os.PathLike], *, source,
             what: str, row: int | None = None, field: str | None = None) -> Path:
    """`path` itself when it stays inside `roots`; else InputError naming `source` (the file
    that named the path), its row or field, `what` was named, and the folders allowed."""
    if inside(path, roots):
        return Path(path)
    allowed = ", ".join(str(r) for r in roots) or "no folder"
    raise InputError(f"{what} resolves to {_real(path) or repr(str(path))}, outside {allowed}; "
                     "paths must stay inside (an absolute path, '..' or a symlink may not lead "
                     "out)", path=source, row=row, field=field)
