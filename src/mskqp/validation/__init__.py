"""Cross-validation of mskqp against itself: the two multibody formulations."""
