"""The worlds a study's runs play in, built once into DIR/worlds/ before any run starts.

A folder's name holds a hash of everything that makes it (layout text, density, disturbance,
seed, package version), so an existing folder is the right one, and a changed layout gets a
new folder. build_world writes into a temporary folder renamed into place at the end: a
folder that exists is complete. Only the parent process builds, before dispatching runs, so
no two processes ever build the same folder and no lock is needed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess import __version__
from ess.study.spec import Study
from ess.world.disturb import THESIS_VERSIONS, disturb_layout, explicit_shifts_like_thesis

THESIS9_COUNT = 9  # §4.1.2: nine objects shifted by ±0.1–0.2 m


def _key(*parts) -> str:
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:12]


def disturbed_layout(layout, version: str, seed: int):
    """The layout disturbed by Table 4.3's `version` or §4.1.2's nine shifts ('thesis9')."""
    rng = np.random.default_rng(seed)
    if version == "thesis9":
        shifts = explicit_shifts_like_thesis(layout, rng, count=THESIS9_COUNT)
        return disturb_layout(layout, 0.0, 0.0, rng, explicit=shifts)
    ratio, sigma = THESIS_VERSIONS[version]
    return disturb_layout(layout, ratio, sigma, rng)


class StudyWorlds:
    """Where each run's truth and prior are; `prepare` builds what is missing."""

    def __init__(self, study: Study, out_dir: Path):
        self.study, self.dir = study, Path(out_dir) / "worlds"
        world = study.world
        self.layout_text = world.read_text(encoding="utf-8") if world.is_file() else None

    def _folder(self, disturbance: str, seed: int) -> Path:
        if self.layout_text is None:  # a built world folder, used as it is
            return self.study.world
        stem = self.study.world.stem
        if disturbance == "none":
            return self.dir / f"{stem}-{_key(self.layout_text, self.study.density, __version__)}"
        key = _key(self.layout_text, self.study.density, disturbance, seed, __version__)
        return self.dir / f"{stem}-{disturbance}-s{seed}-{key}"

    def truth(self, disturbance: str, seed: int) -> Path:
        return self._folder(disturbance, seed if disturbance != "none" else 0)

    def prior(self, disturbance: str) -> Path | None:
        """The PK phase's prior: the study's, else the undisturbed world (None: the truth)."""
        if self.study.prior is not None:
            return self.study.prior
        return None if disturbance == "none" else self._folder("none", 0)

    def prepare(self, needed: set[tuple[str, int]], progress: bool = True) -> None:
        """Builds the undisturbed world and each (disturbance, seed) world not built yet."""
        if self.layout_text is None:
            return
        from ess.world.build import build_world
        from ess.world.layout import load_layout

        wanted = {("none", 0)} | {(d, s if d != "none" else 0) for d, s in needed}
        todo = sorted(w for w in wanted if not (self._folder(*w) / "truth.npz").is_file())
        if not todo:
            return
        layout = load_layout(self.study.world)
        for disturbance, seed in tqdm(todo, desc="worlds", unit="world", disable=not progress):
            moved = layout if disturbance == "none" else disturbed_layout(layout, disturbance,
                                                                          seed)
            build_world(moved, self._folder(disturbance, seed), density=self.study.density,
                        seed=seed, progress=False)
