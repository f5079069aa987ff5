//! Trivariate Bernstein free-form deformation (Sederberg & Parry 1986).
