//! Software rendering: a z-buffer rasterizer with Lambert shading and the 3D-R2N2 camera.
//!
//! Images are RGBA with alpha 0 outside the object, like ShapeNetRendering's PNGs; by default
//! edges are anti-aliased with 2x2 supersampling.

mod camera;
pub mod label;
mod mesh;
mod points;
mod raster;
mod shade;
mod view;

pub use camera::Camera;
pub use mesh::{render_mesh, render_mesh_with};
pub use points::{MAX_POINT_RADIUS_PX, render_points, render_points_with};
pub use shade::RenderOptions;
pub use view::{R2N2_DISTANCE_SCALE, R2N2_FOV_DEG, R2N2_IMAGE_SIZE, R2N2_METADATA_FOV, ViewParams};

#[cfg(test)]
mod tests;
