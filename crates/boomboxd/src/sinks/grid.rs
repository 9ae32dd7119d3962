//! `--grid PATH`: one picture of a run, a row per event — the predicted RGB beside the true RGB, then
//! the predicted depth beside the true depth (the true images drawn from the source's true pose by
//! the same renderer and camera). A green frame marks a prediction the paper's localization
//! criterion counts as right, a red one a miss, grey one without truth.

use std::path::{Path, PathBuf};

use anyhow::Context;
use boombox_infer::Prediction;
use boombox_scene::Rendered;
use image::{Rgb, RgbImage};

use super::{Report, Sink};

/// Pixels between tiles and around the picture.
const GAP: u32 = 6;
/// Width of the frame around a row's predicted tiles.
const FRAME: u32 = 3;
/// Depth shown, mm above the empty floor: from the floor (black) to this height (white).
const DEPTH_RANGE_MM: f32 = 110.0;

/// One event's images.
struct Row {
    predicted_rgb: Option<Vec<u8>>,
    predicted_depth: Option<Vec<f32>>,
    true_rgb: Option<Vec<u8>>,
    true_depth: Option<Vec<f32>>,
    localized: Option<bool>,
}

/// The rows of a run's picture, written as one PNG at the end.
pub struct Grid {
    path: PathBuf,
    width: u32,
    height: u32,
    floor_depth_mm: f32,
    rows: Vec<Row>,
}

impl Grid {
    /// A picture at `path` of images `width` x `height`, depth shown above an empty floor
    /// `floor_depth_mm` from the camera.
    pub fn new(path: &Path, width: u32, height: u32, floor_depth_mm: f64) -> Self {
        Self { path: path.to_path_buf(), width, height, floor_depth_mm: floor_depth_mm as f32, rows: Vec::new() }
    }

    /// Adds an event's row: its prediction, the true view and whether the prediction localized it.
    pub fn add(&mut self, prediction: Option<&Prediction>, truth: Option<&Rendered>, localized: Option<bool>) {
        self.rows.push(Row {
            predicted_rgb: prediction.and_then(|p| p.rgb.clone()),
            predicted_depth: prediction.and_then(|p| p.depth_mm.clone()),
            true_rgb: truth.map(|t| t.rgb.clone()),
            true_depth: truth.map(|t| t.depth_mm.clone()),
            localized,
        });
    }

    /// Rows added so far.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no row was added.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Writes the picture (under a temporary name, then renamed into place).
    pub fn write(&self) -> anyhow::Result<()> {
        let (w, h) = (self.width, self.height);
        let rows = u32::try_from(self.rows.len().max(1)).unwrap_or(u32::MAX);
        let mut picture = RgbImage::from_pixel(4 * w + 6 * GAP, rows * (h + GAP) + GAP, Rgb([255, 255, 255]));
        for (r, row) in self.rows.iter().enumerate() {
            let y = GAP + u32::try_from(r).unwrap_or(u32::MAX) * (h + GAP);
            let frame = match row.localized {
                Some(true) => Rgb([40, 170, 60]),
                Some(false) => Rgb([210, 40, 40]),
                None => Rgb([170, 170, 170]),
            };
            // predicted rgb | true rgb || predicted depth | true depth
            let columns = [GAP, 2 * GAP + w, 4 * GAP + 2 * w, 5 * GAP + 3 * w];
            for x in [columns[0], columns[2]] {
                fill(
                    &mut picture,
                    x.saturating_sub(FRAME),
                    y.saturating_sub(FRAME),
                    w + 2 * FRAME,
                    h + 2 * FRAME,
                    frame,
                );
            }
            let tiles = [
                row.predicted_rgb.as_deref().map(|v| self.rgb_tile(v)),
                row.true_rgb.as_deref().map(|v| self.rgb_tile(v)),
                row.predicted_depth.as_deref().map(|v| self.depth_tile(v)),
                row.true_depth.as_deref().map(|v| self.depth_tile(v)),
            ];
            for (x, tile) in columns.into_iter().zip(tiles) {
                match tile.flatten() {
                    Some(t) => image::imageops::replace(&mut picture, &t, i64::from(x), i64::from(y)),
                    None => fill(&mut picture, x, y, w, h, Rgb([235, 235, 235])),
                }
            }
        }
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        crate::paths::write_whole(&self.path, &super::png_bytes(picture)?)
    }

    fn rgb_tile(&self, rgb: &[u8]) -> Option<RgbImage> {
        RgbImage::from_raw(self.width, self.height, rgb.to_vec())
    }

    fn depth_tile(&self, depth_mm: &[f32]) -> Option<RgbImage> {
        let grey: Vec<u8> = depth_mm
            .iter()
            .flat_map(|&d| {
                let v = if d > 0.0 { ((self.floor_depth_mm - d) / DEPTH_RANGE_MM).clamp(0.0, 1.0) } else { 0.0 };
                let g = (255.0 * v.sqrt()).round() as u8;
                [g, g, g]
            })
            .collect();
        RgbImage::from_raw(self.width, self.height, grey)
    }
}

impl Sink for Grid {
    fn name(&self) -> String {
        format!("the picture {}", self.path.display())
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        let localized = report.line.truth.as_ref().and_then(|t| t.localized);
        self.add(report.output.prediction.as_ref(), report.true_view, localized);
        Ok(())
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        self.write()?;
        tracing::info!("wrote the picture of {} events", self.len());
        Ok(())
    }
}

fn fill(picture: &mut RgbImage, x: u32, y: u32, w: u32, h: u32, colour: Rgb<u8>) {
    for j in y..(y + h).min(picture.height()) {
        for i in x..(x + w).min(picture.width()) {
            picture.put_pixel(i, j, colour);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_framed_by_the_verdict_and_missing_images_are_grey() {
        let dir = std::env::temp_dir().join(format!("boomboxd_grid_{}", std::process::id()));
        let path = dir.join("grid.png");
        let mut grid = Grid::new(&path, 8, 6, 420.0);
        let truth = Rendered {
            width: 8,
            height: 6,
            rgb: vec![200; 8 * 6 * 3],
            depth_mm: vec![395.0; 8 * 6],
            mask: vec![1; 48],
            coverage: vec![1.0; 48],
        };
        grid.add(None, Some(&truth), Some(true));
        grid.add(None, None, Some(false));
        grid.write().unwrap();
        let picture = image::open(&path).unwrap().to_rgb8();
        assert_eq!(picture.dimensions(), (4 * 8 + 6 * GAP, 2 * (6 + GAP) + GAP));
        // Row 0: green frame, grey (missing) prediction, the true rgb, a true depth 25 mm up.
        assert_eq!(*picture.get_pixel(GAP - 1, GAP), Rgb([40, 170, 60]));
        assert_eq!(*picture.get_pixel(GAP, GAP), Rgb([235, 235, 235]));
        assert_eq!(*picture.get_pixel(2 * GAP + 8, GAP), Rgb([200, 200, 200]));
        let g = (255.0 * (25.0f32 / DEPTH_RANGE_MM).sqrt()).round() as u8;
        assert_eq!(*picture.get_pixel(5 * GAP + 24, GAP), Rgb([g, g, g]));
        // Row 1: red frame.
        assert_eq!(*picture.get_pixel(GAP - 1, 2 * GAP + 6), Rgb([210, 40, 40]));
        assert!(!dir.join(".grid.png.partial").exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
