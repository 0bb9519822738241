"""stokes-bem: boundary element Stokes flow for rigid and deforming bodies."""
