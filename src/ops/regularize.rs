//! Deformation regularizers on control-point offsets.
