"""What the benchmarks share: the sample hall they run on, and their JSON output."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ess.memory import keep_freed_memory

keep_freed_memory()  # as `ess` does at start (ess.memory): benchmarks measure the CLI's process

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_HALL = ROOT / "build" / "bench" / "factory_hall"


def ensure_sample_hall(world_dir: Path) -> Path:
    """The bundled sample hall built at 0.1 m (once; 100 points/m² is enough here)."""
    if not (world_dir / "model.bt").is_file():
        from ess.world.build import build_world

        print(f"building the sample hall into {world_dir} ...", file=sys.stderr)
        build_world(ROOT / "config" / "worlds" / "factory_hall.csv", world_dir, density=100.0)
    return world_dir


def write_json(path: Path | None, results: dict) -> None:
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2) + "\n")
