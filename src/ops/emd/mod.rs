//! Earth Mover's distance: exact assignment, approximate auction, differentiable loss.
