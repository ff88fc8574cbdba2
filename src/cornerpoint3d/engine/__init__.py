"""Training and evaluation loops, configs, optimiser and schedule, checkpoints, DDP, logging."""
