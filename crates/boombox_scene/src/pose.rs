//! From a mask to a pose: the paper's minimum-area rectangle of the largest contour
//! ([`pose_from_mask`]) and image moments for sub-pixel work ([`moments`]).
//!
//! Precision. `imageproc::geometry::min_area_rect` rounds its corners outwards to whole units of
//! its point type (floor for the top-left side, ceil for the bottom-right), so on raw pixel
//! indices its corners are off by up to one pixel each, its centre by up to half a pixel and the
//! yaw of a 12-pixel side by several degrees. Its convex hull also works in `i32` (coordinates must
//! be whole numbers whose differences multiply without overflow) and its sort needs distinct
//! points. [`pose_from_mask`] therefore hands it the contour's distinct points on a fine integer
//! grid (at least 2^13 steps across the contour's extent: under 0.02 px, or about 12 um on a
//! 10 cm block), so the rounding is negligible and what is left
//! is the mask's own quantisation: the rectangle runs through the centres of the outline pixels
//! (as OpenCV's does), so its sides come out about one pixel shorter than the block's, while its
//! centre and direction are unbiased. For sub-pixel accuracy (about 0.1 px on a rendered mask
//! and a fraction of a degree on an elongated block) use [`moments`] of the mask or, better, of
//! the coverage.
//!
//! Why a floor-plane rectangle for the pose: the default camera's pixels are not square (the
//! 26 x 15.5 cm floor fills a 128 x 128 image), so a rectangle on the floor is a parallelogram in
//! the image and the image-space rectangle's long side is not the block's long axis. The pixel
//! rectangle (`corners_px`) is kept for the paper's localization metric, which is defined in
//! pixels.
//!
//! Perspective. A block's silhouette is the hull of its magnified top face and of the side
//! faces that look towards the camera, so its centre is not the projection of the block's
//! centre: for the 2.5 cm blocks lying down it is the projection of a point between half height
//! and the top, up to about 1 px from the projected centre near the floor's edges (2 px and more
//! for a standing stick). Unprojecting at [`DEFAULT_UNPROJECT_HEIGHT`] (half height) then errs
//! by up to about 1.8 mm (0.9 px) at the floor's edges; about 0.019 m would halve that.

use boombox_core::{CameraModel, Pose, wrap_positive};
use image::GrayImage;
use imageproc::contours::{BorderType, find_contours};
use imageproc::geometry::{contour_area, min_area_rect};
use imageproc::point::Point;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SceneError, check_image_len, out_of_range};

/// Height above the floor at which mask centres are unprojected by default: half the height of
/// the data set's 2.5 cm blocks lying down, metres.
pub const DEFAULT_UNPROJECT_HEIGHT: f64 = 0.0125;

/// Grid units across the larger extent of a point set handed to `min_area_rect`. imageproc's
/// convex hull casts the points to `i32` and multiplies coordinate differences, so they must stay
/// below 2^14 for the cross products to fit.
const GRID: f64 = 16384.0;

/// imageproc's `min_area_rect` of `points` (any units), computed on a fine integer grid: the
/// points are shifted to their bounding box's corner, scaled so the larger extent spans
/// [`GRID`] units, rounded and deduplicated (the hull's sort needs distinct points), and the
/// rectangle is mapped back. Corners come back in imageproc's order (top-left, top-right,
/// bottom-right, bottom-left) and are exact to 1/16384 of the extent.
fn fine_min_area_rect(points: &[[f64; 2]]) -> [[f64; 2]; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in points {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    let extent = (x1 - x0).max(y1 - y0);
    // A power of two, so that half-pixel coordinates land exactly on the grid.
    let scale = if extent > 0.0 { (GRID / extent).log2().floor().exp2() } else { 1.0 };
    let mut grid: Vec<Point<i64>> = points
        .iter()
        .map(|p| Point::new(((p[0] - x0) * scale).round() as i64, ((p[1] - y0) * scale).round() as i64))
        .collect();
    grid.sort_by_key(|p| (p.x, p.y));
    grid.dedup();
    if grid.is_empty() {
        return [[x0, y0]; 4];
    }
    min_area_rect(&grid).map(|p| [p.x as f64 / scale + x0, p.y as f64 / scale + y0])
}

/// The pose read from a mask by the minimum-area rectangle of its largest outer contour.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MaskPose {
    /// Centre x in the box frame, metres (the floor-plane rectangle's centre).
    pub x: f64,
    /// Centre y in the box frame, metres.
    pub y: f64,
    /// Yaw of the floor-plane rectangle's long side, radians in [0, pi).
    pub yaw: f64,
    /// The image-space minimum-area rectangle (the paper's), corners in the camera's (u, v)
    /// pixel coordinates (pixel centres at half-integers), in imageproc's order (documented as
    /// top-left, top-right, bottom-right, bottom-left; use [`MaskPose::centre_px`] and
    /// [`MaskPose::diagonal_px`] rather than relying on it).
    pub corners_px: [[f32; 2]; 4],
    /// Area enclosed by the contour (shoelace over the outline pixels' centres, as OpenCV's
    /// `contourArea`), pixels; about half the perimeter less than the mask's pixel count.
    pub area_px: f64,
    /// Long side of the floor-plane rectangle, metres (about one pixel short of the block's).
    pub length: f64,
    /// Short side of the floor-plane rectangle, metres.
    pub width: f64,
}

impl MaskPose {
    /// Centre of the pixel rectangle, (u, v).
    pub fn centre_px(&self) -> [f64; 2] {
        let c = self.corners_px;
        let mean = |k: usize| c.iter().map(|p| f64::from(p[k])).sum::<f64>() / 4.0;
        [mean(0), mean(1)]
    }

    /// Diagonal of the pixel rectangle, pixels: the largest distance between two corners.
    pub fn diagonal_px(&self) -> f64 {
        let c = self.corners_px;
        let d = |a: [f32; 2], b: [f32; 2]| f64::from(a[0] - b[0]).hypot(f64::from(a[1] - b[1]));
        let mut best = 0.0f64;
        for i in 0..4 {
            for j in i + 1..4 {
                best = best.max(d(c[i], c[j]));
            }
        }
        best
    }

    /// The planar pose (x, y, yaw).
    pub fn pose(&self) -> Pose {
        Pose { x: self.x, y: self.y, yaw: self.yaw }
    }
}

/// The unprojection plane must lie between the floor (z = 0: nothing below it is visible) and the
/// camera (where the unprojection degenerates).
pub(crate) fn check_height(camera: &CameraModel, height: f64) -> Result<()> {
    if height.is_finite() && height >= 0.0 && height < camera.height {
        Ok(())
    } else {
        Err(out_of_range(
            "unproject height",
            height,
            &format!("a height in metres above the floor and below the camera: 0 <= height < {}", camera.height),
        ))
    }
}

/// Reads the pose of the largest blob in `mask` (`camera.height_px` rows of `camera.width`
/// bytes, non-zero = block): its largest outer contour (imageproc's `find_contours`, by the
/// enclosed area), the minimum-area rectangle of that contour (imageproc's `min_area_rect`), the
/// centre unprojected to the box frame at `height` above the floor
/// ([`DEFAULT_UNPROJECT_HEIGHT`] for a lying block), and the yaw of the long side, mod pi.
///
/// Returns `Ok(None)` for an empty mask. See the module docs for the precision.
pub fn pose_from_mask(mask: &[u8], camera: &CameraModel, height: f64) -> Result<Option<MaskPose>> {
    camera.validate()?;
    check_image_len("mask", mask.len(), camera, 1)?;
    check_height(camera, height)?;
    // imageproc's border following starts an outer border only at a foreground pixel whose left
    // neighbour is background, so a blob touching the image's left edge would be missed (or taken
    // for a hole): pad the mask with one background pixel all round.
    let (w, h) = (camera.width as usize, camera.height_px as usize);
    let mut padded = vec![0u8; (w + 2) * (h + 2)];
    for (row, src) in mask.chunks_exact(w).enumerate() {
        padded[(row + 1) * (w + 2) + 1..(row + 1) * (w + 2) + 1 + w].copy_from_slice(src);
    }
    let image = GrayImage::from_raw(camera.width + 2, camera.height_px + 2, padded).ok_or(SceneError::ImageSize {
        what: "mask",
        expected: camera.pixel_count(),
        actual: mask.len(),
        width: camera.width,
        height: camera.height_px,
    })?;
    let contours = find_contours::<i64>(&image);
    let Some((points, area_px)) = contours
        .iter()
        .filter(|c| c.border_type == BorderType::Outer && !c.points.is_empty())
        .map(|c| (&c.points, contour_area(&c.points)))
        .max_by(|a, b| a.1.total_cmp(&b.1).then(a.0.len().cmp(&b.0.len())))
    else {
        return Ok(None);
    };

    // The paper's rectangle, in pixels (pixel centres at half-integers).
    // Padded pixel (x, y) is mask pixel (x - 1, y - 1), whose centre is at (x - 0.5, y - 0.5).
    let centres: Vec<[f64; 2]> = points.iter().map(|p| [p.x as f64 - 0.5, p.y as f64 - 0.5]).collect();
    let corners_px = fine_min_area_rect(&centres).map(|p| [p[0] as f32, p[1] as f32]);
    // The pose's rectangle, on the plane at `height`, metres.
    let floor: Vec<[f64; 2]> = centres
        .iter()
        .map(|&uv| {
            let q = camera.unproject(uv, height);
            [q[0], q[1]]
        })
        .collect();
    let r = fine_min_area_rect(&floor);
    let x = r.iter().map(|p| p[0]).sum::<f64>() / 4.0;
    let y = r.iter().map(|p| p[1]).sum::<f64>() / 4.0;
    // The corner farthest from r[0] is its opposite; the other two are its neighbours (this does
    // not rely on the order of the corners).
    let d = |i: usize| (r[i][0] - r[0][0]).hypot(r[i][1] - r[0][1]);
    let far = (1..4).max_by(|&i, &j| d(i).total_cmp(&d(j))).unwrap_or(2);
    let mut sides = (1..4).filter(|&i| i != far).map(|i| [r[i][0] - r[0][0], r[i][1] - r[0][1]]);
    let a = sides.next().unwrap_or([0.0, 0.0]);
    let b = sides.next().unwrap_or([0.0, 0.0]);
    let (la, lb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
    let (long, length, width) = if la >= lb { (a, la, lb) } else { (b, lb, la) };
    let yaw = if length > 0.0 { wrap_positive(long[1].atan2(long[0]), std::f64::consts::PI) } else { 0.0 };
    Ok(Some(MaskPose { x, y, yaw, corners_px, area_px, length, width }))
}

/// Zeroth, first and second image moments of a weighted image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    /// Sum of the weights (the pixel count for a 0/1 mask, the covered area for coverage).
    pub mass: f64,
    /// Weighted centroid of the pixel centres, (u, v) pixels.
    pub centroid_px: [f64; 2],
    /// Central second moment along u per unit mass, px^2, including each pixel's own 1/12
    /// (a pixel is a unit square, not a point), so that it matches the continuous shape.
    pub mu20: f64,
    /// Central mixed moment u-v per unit mass, px^2.
    pub mu11: f64,
    /// Central second moment along v per unit mass, px^2, including each pixel's own 1/12.
    pub mu02: f64,
}

impl Moments {
    /// The centroid unprojected to the box frame at `height` above the floor, (x, y) metres.
    pub fn centre(&self, camera: &CameraModel, height: f64) -> [f64; 2] {
        let p = camera.unproject(self.centroid_px, height);
        [p[0], p[1]]
    }

    /// Floor-plane covariance (xx, xy, yy) up to the common factor depth^2.
    fn floor_cov(&self, camera: &CameraModel) -> (f64, f64, f64) {
        let (a, b) = (1.0 / camera.fx, 1.0 / camera.fy);
        (a * a * self.mu20, -a * b * self.mu11, b * b * self.mu02)
    }

    /// Yaw of the principal (long) axis in the box frame, radians in [0, pi). The pixels are not
    /// square, so the moments are mapped to the floor plane first. Meaningless when
    /// [`Moments::elongation`] is close to 1 (a cube's square, whose second moments are the same
    /// in every direction).
    pub fn yaw(&self, camera: &CameraModel) -> f64 {
        let (xx, xy, yy) = self.floor_cov(camera);
        wrap_positive(0.5 * (2.0 * xy).atan2(xx - yy), std::f64::consts::PI)
    }

    /// Ratio of the principal axes' standard deviations in the floor plane (>= 1): about the
    /// length-to-width ratio of a rectangle.
    pub fn elongation(&self, camera: &CameraModel) -> f64 {
        let (xx, xy, yy) = self.floor_cov(camera);
        let mean = (xx + yy) / 2.0;
        let diff = ((xx - yy) / 2.0).hypot(xy);
        let (l1, l2) = (mean + diff, (mean - diff).max(0.0));
        if l2 > 0.0 { (l1 / l2).sqrt() } else { f64::INFINITY }
    }
}

/// Moments of `image` (`camera.height_px` rows of `camera.width` weights: a 0/1 mask as `u8`, or
/// the coverage as `f32`); `Ok(None)` when all weights are zero. Weights must be finite and >= 0.
pub fn moments<T: Copy + Into<f64>>(image: &[T], camera: &CameraModel) -> Result<Option<Moments>> {
    camera.validate()?;
    check_image_len("moments image", image.len(), camera, 1)?;
    let w = camera.width as usize;
    let (mut m0, mut mu, mut mv) = (0.0f64, 0.0f64, 0.0f64);
    for (i, &p) in image.iter().enumerate() {
        let v: f64 = p.into();
        if !(v.is_finite() && v >= 0.0) {
            return Err(out_of_range("moments weight", v, "a finite weight >= 0"));
        }
        if v > 0.0 {
            m0 += v;
            mu += v * ((i % w) as f64 + 0.5);
            mv += v * ((i / w) as f64 + 0.5);
        }
    }
    if m0 == 0.0 {
        return Ok(None);
    }
    let (cu, cv) = (mu / m0, mv / m0);
    let (mut s20, mut s11, mut s02) = (0.0f64, 0.0f64, 0.0f64);
    for (i, &p) in image.iter().enumerate() {
        let v: f64 = p.into();
        if v > 0.0 {
            let du = (i % w) as f64 + 0.5 - cu;
            let dv = (i / w) as f64 + 0.5 - cv;
            s20 += v * du * du;
            s11 += v * du * dv;
            s02 += v * dv * dv;
        }
    }
    Ok(Some(Moments {
        mass: m0,
        centroid_px: [cu, cv],
        mu20: s20 / m0 + 1.0 / 12.0,
        mu11: s11 / m0,
        mu02: s02 / m0 + 1.0 / 12.0,
    }))
}
