"""The ESS algorithm (thesis chapter 3): grid2d, candidates, visibility, selection, ordering."""
