"""Neural networks: shared layers, the generator, template banks, the pose VAE, and the assembled model."""
