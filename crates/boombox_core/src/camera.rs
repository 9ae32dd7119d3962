//! The top-down [`CameraModel`]: a pinhole camera above the floor and the crop that makes the
//! image, which maps pixels to the box frame and back.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, positive};
use crate::geometry::BoxGeometry;

/// Pinhole camera looking straight down at the floor, and the crop that makes the image.
///
/// Pixel u grows with x and pixel v grows with -y (image rows run from the +y wall to the -y
/// wall). Pixel centres are at half-integers. In a config file a partial table takes the missing
/// fields from [`CameraModel::default`] (not from a camera cropped to a configured floor);
/// unknown fields are refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraModel {
    /// Height of the optical centre above the floor, metres.
    pub height: f64,
    /// Focal length in pixels along u.
    pub fx: f64,
    /// Focal length in pixels along v.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height_px: u32,
}

impl CameraModel {
    /// The camera whose `size` x `size` image is exactly the floor of `geometry`, seen from
    /// `height` above the floor centre.
    pub fn cropped_to_floor(geometry: &BoxGeometry, height: f64, size: u32) -> Self {
        let s = f64::from(size);
        Self {
            height,
            fx: s * height / geometry.length,
            fy: s * height / geometry.width,
            cx: s / 2.0,
            cy: s / 2.0,
            width: size,
            height_px: size,
        }
    }

    /// Largest image side accepted, pixels (the data set's images are 128 x 128): larger images
    /// would take minutes to render and gigabytes to hold.
    pub const MAX_SIDE_PX: u32 = 4096;

    /// Checks that the height and focal lengths are finite and positive, the principal point
    /// finite and the image 1 ..= [`CameraModel::MAX_SIDE_PX`] pixels in each direction.
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("camera height", self.height)?;
        positive("fx", self.fx)?;
        positive("fy", self.fy)?;
        for (field, value) in [("cx", self.cx), ("cy", self.cy)] {
            if !value.is_finite() {
                return Err(CoreError::OutOfRange { field, value, expected: "a finite value".into() });
            }
        }
        for (field, value) in [("image width", self.width), ("image height", self.height_px)] {
            if !(1..=Self::MAX_SIDE_PX).contains(&value) {
                return Err(CoreError::OutOfRange {
                    field,
                    value: f64::from(value),
                    expected: format!("1 ..= {} pixels", Self::MAX_SIDE_PX),
                });
            }
        }
        Ok(())
    }

    /// Number of pixels, width x height.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height_px as usize
    }

    /// Projects a box-frame point to pixel coordinates (u, v); `None` at or above the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let d = self.height - p[2];
        (d > 0.0).then(|| [self.cx + self.fx * p[0] / d, self.cy - self.fy * p[1] / d])
    }

    /// The box-frame point at height `z` seen at pixel (u, v).
    pub fn unproject(&self, uv: [f64; 2], z: f64) -> [f64; 3] {
        let d = self.height - z;
        [(uv[0] - self.cx) * d / self.fx, -(uv[1] - self.cy) * d / self.fy, z]
    }
}

impl Default for CameraModel {
    /// 128 x 128 crop of the default floor from 0.42 m above its centre.
    fn default() -> Self {
        Self::cropped_to_floor(&BoxGeometry::default(), 0.42, 128)
    }
}
