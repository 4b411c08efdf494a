"""Training: typed run configs, the deterministic distributed sampler, the training loop for every variant."""
