"""The offline command-line tools: convert, synth, train, evaluate, render (entry points in pyproject.toml)."""
