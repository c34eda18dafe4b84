"""Readers and generators that produce `Sequence`s, and the training windows."""
