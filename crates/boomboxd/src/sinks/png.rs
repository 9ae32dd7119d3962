//! [`Pngs`] (`--png DIR`): each event's predicted images as PNG files.

use std::path::{Path, PathBuf};

use anyhow::Context;
use boombox_infer::Prediction;

use super::{Report, Sink};
use crate::pipeline::EventOutput;

/// Each event's predicted images in a folder: `event_NNNN_rgb.png` and `event_NNNN_depth.png`.
pub struct Pngs {
    dir: PathBuf,
}

impl Pngs {
    /// Images into the folder `dir`, created if missing; refused at once when `dir` is a file.
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        if dir.is_file() {
            anyhow::bail!("--png {} is a file: expected a folder for the event images", dir.display());
        }
        std::fs::create_dir_all(dir).with_context(|| format!("creating the PNG folder {}", dir.display()))?;
        Ok(Self { dir: dir.to_path_buf() })
    }
}

impl Sink for Pngs {
    fn name(&self) -> String {
        format!("the PNG output {}", self.dir.display())
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        write_pngs(&self.dir, report.index, report.output)
    }
}

/// Writes an event's predicted images as PNGs into `dir`: `event_NNNN_rgb.png` and
/// `event_NNNN_depth.png` ([`prediction_pngs`]), each encoded in memory and written whole
/// ([`crate::paths::write_whole`]), so a failed write leaves no half image.
fn write_pngs(dir: &Path, index: usize, out: &EventOutput) -> anyhow::Result<()> {
    let Some(p) = &out.prediction else { return Ok(()) };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (rgb, depth) = prediction_pngs(p)?;
    for (kind, png) in [("rgb", rgb), ("depth", depth)] {
        if let Some(png) = png {
            crate::paths::write_whole(&dir.join(format!("event_{index:04}_{kind}.png")), &png)?;
        }
    }
    Ok(())
}

/// A PNG file's bytes.
pub type PngBytes = Vec<u8>;

/// A prediction's images as PNG: the RGB (rgb8) and the depth (16-bit grey, mm), where it has them.
pub fn prediction_pngs(p: &Prediction) -> anyhow::Result<(Option<PngBytes>, Option<PngBytes>)> {
    let (width, height) = (p.width, p.height);
    let rgb = match &p.rgb {
        Some(rgb) => {
            let image = image::RgbImage::from_raw(width, height, rgb.clone()).with_context(|| {
                format!(
                    "the predicted rgb image: expected {} bytes for {width} x {height} x 3, got {}",
                    width * height * 3,
                    rgb.len()
                )
            })?;
            Some(png_bytes(image)?)
        }
        None => None,
    };
    let depth = match &p.depth_mm {
        Some(depth) => {
            let mm: Vec<u16> = depth.iter().map(|&d| d.round().clamp(0.0, 65535.0) as u16).collect();
            let image = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(width, height, mm).with_context(|| {
                format!(
                    "the predicted depth image: expected {} values for {width} x {height}, got {}",
                    width * height,
                    depth.len()
                )
            })?;
            Some(png_bytes(image)?)
        }
        None => None,
    };
    Ok((rgb, depth))
}

/// `image` encoded as PNG, in memory (written out by [`crate::paths::write_whole`], which checks
/// every write).
pub fn png_bytes(image: impl Into<image::DynamicImage>) -> anyhow::Result<Vec<u8>> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    image.into().write_to(&mut bytes, image::ImageFormat::Png).context("encoding a PNG")?;
    Ok(bytes.into_inner())
}
