"""Measuring models: the paper's metrics, the side-by-side evaluation table, and checks of the paper's claims."""
