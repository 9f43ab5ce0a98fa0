"""Variant sweeps of thesis chapter 4 (`ess study`): spec, runs, results, plots."""
