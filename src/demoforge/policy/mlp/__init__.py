"""A chunked MLP: a deterministic residual MLP from the state to an action chunk."""
