"""Files the core reads and writes: take files, our model checkpoints, reference imports, atomic writes."""
