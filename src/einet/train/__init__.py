"""Training: the paper's optimiser and schedule, checkpoints that resume exactly, validation AR@N."""
