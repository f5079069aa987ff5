//! A viewpoint in 3D-R2N2's parametrisation and its `rendering_metadata.txt` line format.

use crate::{Error, Result};

/// Side of a 3D-R2N2 (ShapeNetRendering) image in pixels: 127 plus a 10-pixel crop margin.
pub const R2N2_IMAGE_SIZE: u32 = 137;

/// `cfg.RENDERING.MAX_CAMERA_DIST` in 3D-R2N2 (lib/config.py): the metadata stores
/// `distance / R2N2_DISTANCE_SCALE`.
pub const R2N2_DISTANCE_SCALE: f32 = 1.75;

/// The field of view 3D-R2N2's images were really rendered with, in degrees.
///
/// Its renderer (lib/blender_renderer.py, `setViewpoint`) receives `fov = 25` and writes it
/// into the metadata, but never applies it: the camera keeps Blender's default 35 mm lens on
/// a 32 mm sensor, so both fields of view of the square image are `2 atan(16 / 35)`.
/// Mesh R-CNN's `get_blender_intrinsic_matrix` (shapenet/utils/coords.py), extracted from
/// Blender, has focal `2.1875 = 35 / 16` in NDC, which is the same lens. At fov 25 the
/// ShapeNet objects (diagonal 1, seen from 1.14 to 1.66) would not fit in the frame.
pub const R2N2_FOV_DEG: f32 = 49.134_342;

/// The value 3D-R2N2 writes in the metadata's fov column (see [`R2N2_FOV_DEG`]).
pub const R2N2_METADATA_FOV: f32 = 25.0;

/// Where the camera is, in degrees and world units (see [`crate::render::Camera::from_view`]
/// for the exact convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewParams {
    /// Rotation of the camera about the up axis (+Y); 0 looks at the object's front (+X).
    pub azimuth_deg: f32,
    /// Angle of the camera above the horizontal plane; positive looks down on the object.
    pub elevation_deg: f32,
    /// Roll of the camera about its viewing axis (always 0 in 3D-R2N2).
    pub inplane_deg: f32,
    /// Distance from the camera to the origin, in world units (metadata ratio times 1.75).
    pub distance: f32,
    /// Vertical field of view the camera really uses.
    pub fov_deg: f32,
}

impl ViewParams {
    /// Checks every field: finite angles, a positive finite distance, a fov in (0, 180).
    pub fn validate(&self) -> Result<()> {
        let angles = [self.azimuth_deg, self.elevation_deg, self.inplane_deg];
        if !angles.iter().all(|a| a.is_finite()) {
            return Err(Error::InvalidArgument(format!("view angles must be finite, got {self:?}")));
        }
        if !(self.distance.is_finite() && self.distance > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "view distance must be positive and finite, got {}",
                self.distance
            )));
        }
        if !(self.fov_deg > 0.0 && self.fov_deg < 180.0) {
            return Err(Error::InvalidArgument(format!(
                "field of view must be in (0, 180) degrees, got {}",
                self.fov_deg
            )));
        }
        Ok(())
    }

    /// Parses one line of a 3D-R2N2 `rendering_metadata.txt`:
    /// `azimuth elevation in_plane distance_ratio fov`. The distance is `ratio * 1.75`; the fov
    /// column is read but replaced by [`R2N2_FOV_DEG`], the lens the images were rendered with.
    pub fn from_r2n2_metadata_line(line: &str) -> Result<Self> {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != 5 {
            return Err(Error::InvalidArgument(format!(
                "a rendering_metadata.txt line has 5 numbers (azimuth elevation in_plane distance_ratio fov), got {} in {line:?}",
                fields.len()
            )));
        }
        let mut v = [0f32; 5];
        for (slot, f) in v.iter_mut().zip(&fields) {
            *slot = f.parse::<f32>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                Error::InvalidArgument(format!("{f:?} is not a finite number in metadata line {line:?}"))
            })?;
        }
        let view = ViewParams {
            azimuth_deg: v[0],
            elevation_deg: v[1],
            inplane_deg: v[2],
            distance: v[3] * R2N2_DISTANCE_SCALE,
            fov_deg: R2N2_FOV_DEG,
        };
        view.validate()?;
        Ok(view)
    }

    /// Formats the view as 3D-R2N2 does (fov column `25`). Only views with the 3D-R2N2 lens
    /// ([`R2N2_FOV_DEG`]) can be written, since the format cannot record another one.
    pub fn to_r2n2_metadata_line(&self) -> Result<String> {
        self.validate()?;
        if (self.fov_deg - R2N2_FOV_DEG).abs() > 1e-3 {
            return Err(Error::InvalidArgument(format!(
                "rendering_metadata.txt can only describe the 3D-R2N2 lens ({R2N2_FOV_DEG} degrees), this view has fov {}",
                self.fov_deg
            )));
        }
        Ok(format!(
            "{} {} {} {} {}",
            self.azimuth_deg,
            self.elevation_deg,
            self.inplane_deg,
            self.distance / R2N2_DISTANCE_SCALE,
            R2N2_METADATA_FOV
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r2n2_fov_is_blenders_default_lens() {
        // 35 mm focal length on a 32 mm sensor.
        let fov = 2.0 * (16.0f64 / 35.0).atan().to_degrees();
        assert!((fov as f32 - R2N2_FOV_DEG).abs() < 1e-4, "{fov}");
    }

    #[test]
    fn metadata_line_round_trip_and_errors() {
        // A line as written by 3D-R2N2's tools/render_models.py.
        let v = ViewParams::from_r2n2_metadata_line("293.5 26.25 0 0.8 25\n").unwrap();
        assert_eq!(v.azimuth_deg, 293.5);
        assert_eq!(v.elevation_deg, 26.25);
        assert!((v.distance - 1.4).abs() < 1e-6);
        assert_eq!(v.fov_deg, R2N2_FOV_DEG);
        let line = v.to_r2n2_metadata_line().unwrap();
        assert_eq!(ViewParams::from_r2n2_metadata_line(&line).unwrap(), v);
        assert!(line.ends_with(" 25"), "{line}");

        assert!(ViewParams::from_r2n2_metadata_line("1 2 3 4").is_err());
        let e = ViewParams::from_r2n2_metadata_line("1 2 x 0.7 25").unwrap_err();
        assert!(e.to_string().contains("\"x\""), "{e}");
        assert!(ViewParams::from_r2n2_metadata_line("1 2 0 -0.7 25").is_err());
        assert!(ViewParams::from_r2n2_metadata_line("1 2 0 NaN 25").is_err());
        let other_lens = ViewParams { fov_deg: 30.0, ..v };
        assert!(other_lens.to_r2n2_metadata_line().is_err());
    }
}
