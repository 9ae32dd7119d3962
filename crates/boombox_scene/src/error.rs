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
    /// A core value (camera, geometry, pose) failed its own check.
    #[error(transparent)]
    Core(#[from] CoreError),
}

/// `Result` with [`SceneError`].
pub type Result<T, E = SceneError> = std::result::Result<T, E>;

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
