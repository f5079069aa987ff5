//! Software rendering: a z-buffer rasterizer with Lambert shading and the 3D-R2N2 camera.
