"""ACT (Zhao et al. 2023): a transformer CVAE over action chunks; its config and network."""
