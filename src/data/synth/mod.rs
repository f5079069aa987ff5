//! The procedural five-category dataset: parametric shapes in the ShapeNetCore v1 frame.
