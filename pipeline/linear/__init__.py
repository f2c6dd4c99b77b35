"""Linear models of the smooth bodies (thesis 3.2, appendix A): discretisation, the optimal
regulator, the regulated reference motion X_r, and the linearised cycle the field is built on."""
