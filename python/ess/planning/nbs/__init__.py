"""The Next-Best-Scan phase (thesis §3.4): `NbsPhase` owns the models and the rules,
`NbsPlanner` samples candidates and decides, `core` wraps the C++ operations."""

from ess.planning.nbs.decision import Decision, NbsPlanner
from ess.planning.nbs.phase import CloudUse, NbsPhase

__all__ = ["CloudUse", "Decision", "NbsPhase", "NbsPlanner"]
