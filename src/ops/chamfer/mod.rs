//! Chamfer distance between point sets.
