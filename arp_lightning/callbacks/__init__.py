"""Lightning callbacks: rollout evaluation, cycle-consistency, reward curves."""
