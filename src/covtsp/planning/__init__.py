"""Revisit planning: VLU map, Algorithm 1 selection, cost models, backtracking, revisiting."""
