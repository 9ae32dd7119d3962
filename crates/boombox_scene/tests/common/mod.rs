//! Shared test helpers: random poses and exact 2-D polygon geometry, independent of the renderer.

#![allow(dead_code)]

use boombox_core::{BlockPose, CameraModel, Shape};
use boombox_scene::GrainPhases;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A deterministic test RNG.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A grain placement drawn from `rng(seed)`: the draws a seeded render made before the noise moved
/// to the simulator, so a clean render of a seed is the image it was.
pub fn grain(seed: u64) -> GrainPhases {
    let mut r = rng(seed);
    GrainPhases::from_unit([r.random(), r.random(), r.random()])
}

/// Projected corners of a block (pixels).
pub fn projected_corners(cam: &CameraModel, pose: &BlockPose, size: [f64; 3]) -> Vec<[f64; 2]> {
    pose.corners(size).iter().map(|&c| cam.project(c).expect("below the camera")).collect()
}

/// Whether every projected corner lies inside the image with `margin` pixels to spare.
pub fn fits_image(cam: &CameraModel, pose: &BlockPose, size: [f64; 3], margin: f64) -> bool {
    projected_corners(cam, pose, size).iter().all(|p| {
        p[0] >= margin
            && p[0] <= f64::from(cam.width) - margin
            && p[1] >= margin
            && p[1] <= f64::from(cam.height_px) - margin
    })
}

/// A random block lying flat on one of its long faces (or any face for the cube) anywhere on the
/// floor such that its whole projection stays 1 px inside the image.
pub fn random_lying(cam: &CameraModel, r: &mut ChaCha8Rng) -> (Shape, [f64; 3], BlockPose) {
    loop {
        let shape = Shape::ALL[r.random_range(0..3)];
        let size = shape.default_size();
        let pose = BlockPose::lying(
            r.random_range(-0.13..0.13),
            r.random_range(-0.0775..0.0775),
            r.random_range(0.0..std::f64::consts::TAU),
            size,
        );
        if fits_image(cam, &pose, size, 1.0) {
            return (shape, size, pose);
        }
    }
}

/// Convex hull (counter-clockwise in (u, v) with v down means clockwise on screen; the sign does
/// not matter to the helpers below), by gift wrapping: deliberately not the renderer's algorithm.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let start = (0..points.len()).min_by(|&a, &b| points[a][0].total_cmp(&points[b][0])).expect("points");
    let mut hull = vec![];
    let mut p = start;
    loop {
        hull.push(points[p]);
        let mut q = (p + 1) % points.len();
        for r in 0..points.len() {
            let (a, b, c) = (points[p], points[q], points[r]);
            let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            let farther = (c[0] - a[0]).hypot(c[1] - a[1]) > (b[0] - a[0]).hypot(b[1] - a[1]);
            if cross < -1e-12 || (cross.abs() <= 1e-12 && farther) {
                q = r;
            }
        }
        p = q;
        if p == start || hull.len() > points.len() {
            break;
        }
    }
    hull
}

/// Signed area (shoelace) of a polygon.
pub fn signed_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1]).sum::<f64>() / 2.0
}

/// Centroid of a simple polygon.
pub fn polygon_centroid(poly: &[[f64; 2]]) -> [f64; 2] {
    let n = poly.len();
    let a = signed_area(poly);
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        let k = p[0] * q[1] - q[0] * p[1];
        cx += (p[0] + q[0]) * k;
        cy += (p[1] + q[1]) * k;
    }
    [cx / (6.0 * a), cy / (6.0 * a)]
}

/// Area of the convex polygon `poly` inside the axis-aligned square [x0, x0+1] x [y0, y0+1]
/// (Sutherland-Hodgman clipping).
pub fn overlap_with_pixel(poly: &[[f64; 2]], x0: f64, y0: f64) -> f64 {
    let mut out = poly.to_vec();
    // Each clip keeps the points with s * p[axis] <= s * bound.
    for (axis, bound, s) in [(0, x0, -1.0), (0, x0 + 1.0, 1.0), (1, y0, -1.0), (1, y0 + 1.0, 1.0)] {
        let input = std::mem::take(&mut out);
        let n = input.len();
        for i in 0..n {
            let (p, q) = (input[i], input[(i + 1) % n]);
            let (pin, qin) = (s * p[axis] <= s * bound, s * q[axis] <= s * bound);
            if pin {
                out.push(p);
            }
            if pin != qin {
                let t = (bound - p[axis]) / (q[axis] - p[axis]);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        if out.is_empty() {
            return 0.0;
        }
    }
    signed_area(&out).abs()
}

/// Smallest angle between two axis directions `period` apart-symmetric, degrees.
pub fn angle_diff_deg(a: f64, b: f64, period: f64) -> f64 {
    let d = (a - b).rem_euclid(period);
    d.min(period - d).to_degrees()
}

/// Area and central second moments per unit area of a simple polygon: (area, centroid, mu20,
/// mu11, mu02), closed-form (Green's theorem).
pub fn polygon_moments(poly: &[[f64; 2]]) -> (f64, [f64; 2], f64, f64, f64) {
    let n = poly.len();
    let (mut a, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let ([x0, y0], [x1, y1]) = (poly[i], poly[(i + 1) % n]);
        let c = x0 * y1 - x1 * y0;
        a += c / 2.0;
        sxx += c * (x0 * x0 + x0 * x1 + x1 * x1) / 12.0;
        syy += c * (y0 * y0 + y0 * y1 + y1 * y1) / 12.0;
        sxy += c * (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) / 24.0;
    }
    let c = polygon_centroid(poly);
    (a.abs(), c, sxx / a - c[0] * c[0], sxy / a - c[0] * c[1], syy / a - c[1] * c[1])
}

/// Yaw in [0, pi) of the principal axis of pixel-space second moments, mapped to the floor plane
/// of `cam` (x = u / fx, y = -v / fy up to a common factor).
pub fn floor_yaw(cam: &CameraModel, mu20: f64, mu11: f64, mu02: f64) -> f64 {
    let (a, b) = (1.0 / cam.fx, 1.0 / cam.fy);
    let (xx, xy, yy) = (a * a * mu20, -a * b * mu11, b * b * mu02);
    (0.5 * (2.0 * xy).atan2(xx - yy)).rem_euclid(std::f64::consts::PI)
}

/// Perimeter of a polygon.
pub fn perimeter(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| (poly[(i + 1) % n][0] - poly[i][0]).hypot(poly[(i + 1) % n][1] - poly[i][1])).sum()
}

/// The most that 4 x 4 stratified rays can miscount a silhouette's area: an edge aligned with
/// the sample grid is off by up to 1/8 of a pixel along its whole length.
pub fn coverage_area_tolerance(poly: &[[f64; 2]]) -> f64 {
    perimeter(poly) / 8.0
}

/// A 128 x 128 mask with ones in the given columns and rows.
pub fn rect_mask(cols: std::ops::Range<usize>, rows: std::ops::Range<usize>) -> Vec<u8> {
    let mut m = vec![0u8; 128 * 128];
    for r in rows {
        for c in cols.clone() {
            m[r * 128 + c] = 1;
        }
    }
    m
}
