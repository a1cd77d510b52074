"""The static-optimization problem of every frame, built from terms: the equations of
motion, λ*, reserves and the objective, in full or reduced form."""
