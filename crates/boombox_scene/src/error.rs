//! The one error type of `boombox_scene`.

use boombox_core::CoreError;

/// Everything that can go wrong in `boombox_scene`. Messages state the expected and the actual value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// An image buffer has the wrong number of elements for the camera's image size.
    #[error("{what} has {actual} elements: expected {expected} ({width} x {height} image)")]
    ImageSize {
        /// Which buffer, e.g. "mask".
        what: &'static str,
        /// Elements the camera's image size needs (width x height, times channels).
        expected: usize,
        /// Elements given.
        actual: usize,
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
    },
    /// Two buffers that must match in size do not.
    #[error("{what}: sizes differ: expected {expected} elements, got {actual}")]
    SizeMismatch {
        /// What was compared, e.g. "iou masks".
        what: &'static str,
        /// Size of the first buffer.
        expected: usize,
        /// Size of the second buffer.
        actual: usize,
    },
    /// A value lies outside the range it must have (render config, block size, heights).
    #[error("{field} {value} is out of range: expected {expected}")]
    OutOfRange {
        /// Name of the field or argument.
        field: &'static str,
        /// The value found.
        value: f64,
        /// The bound it broke, in words.
        expected: String,
    },
    /// The ground-truth mask has no foreground pixel, so there is nothing to score against.
    #[error("{what} is empty: expected at least one foreground pixel, got 0")]
    EmptyTruth {
        /// Which input, e.g. "truth mask".
        what: &'static str,
    },
    /// None of the camera's rays meets the block.
    #[error(
        "the block at {position:?} m of size {size:?} m meets none of the camera's {rays_per_px} rays per pixel: \
         expected a block in the camera's view (is it outside the bin, or smaller than the ray spacing?)"
    )]
    OutOfView {
        /// The block's centre, box frame, metres.
        position: [f64; 3],
        /// The block's extents, metres.
        size: [f64; 3],
        /// Rays cast per pixel.
        rays_per_px: u32,
    },
    /// The camera's optical centre lies inside the block, so nothing of it can be imaged.
    #[error(
        "the camera ({camera_height} m above the floor centre) is inside the block at {position:?} m of size \
         {size:?} m: expected the block away from the camera"
    )]
    CameraInBlock {
        /// The block's centre, box frame, metres.
        position: [f64; 3],
        /// The block's extents, metres.
        size: [f64; 3],
        /// Height of the camera above the floor, metres.
        camera_height: f64,
    },
    /// A core value (camera, geometry, pose) failed its own check.
    #[error(transparent)]
    Core(#[from] CoreError),
}

/// `Result` with [`SceneError`].
pub type Result<T, E = SceneError> = std::result::Result<T, E>;

/// Largest |x| or |y| of a pose accepted by the metrics, metres: far beyond any bin, and small
/// enough that centre errors in centimetres cannot overflow.
pub const MAX_POSITION_M: f64 = 1_000.0;

pub(crate) fn out_of_range(field: &'static str, value: f64, expected: &str) -> SceneError {
    SceneError::OutOfRange { field, value, expected: expected.into() }
}

/// Checks that an image buffer has `channels` values per pixel of the camera's image.
pub(crate) fn check_image_len(
    what: &'static str,
    len: usize,
    camera: &boombox_core::CameraModel,
    channels: usize,
) -> Result<()> {
    let expected = camera.pixel_count() * channels;
    if len == expected {
        Ok(())
    } else {
        Err(SceneError::ImageSize { what, expected, actual: len, width: camera.width, height: camera.height_px })
    }
}
