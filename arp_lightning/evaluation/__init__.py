"""Rollouts, expert-normalized scores, cycle-consistency and the evaluate / cycle stages."""
