"""CoopDiff: diffusion schedule and samplers, networks, losses, baselines."""
