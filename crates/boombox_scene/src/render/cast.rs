//! Ray casting against the block: the block as an oriented box in camera-centred terms (the slab
//! test), the pixels it can cover (its projected footprint and silhouette), and the check that the
//! camera can see it at all.

use boombox_core::{BlockPose, CameraModel};

use crate::error::{Result, SceneError, out_of_range};
use crate::render::bin::shade;
use crate::render::grain::Grain;
use crate::render::hull::silhouette_edges;

/// The block as an oriented box in camera-centred terms, ready for many rays.
pub(crate) struct BoxCaster {
    /// Camera origin in the block frame.
    origin: [f64; 3],
    /// Block-frame direction of the ray for (dx, dy) = (0, 0): -R^T e_z.
    base: [f64; 3],
    /// Block-frame images of the box x and y axes: R^T e_x, R^T e_y.
    ex: [f64; 3],
    ey: [f64; 3],
    half: [f64; 3],
    /// Shaded wood colour for each face (+x, -x, +y, -y, +z, -z), before grain.
    face_rgb: [[f64; 3]; 6],
}

impl BoxCaster {
    pub(crate) fn new(block: &BlockPose, size: [f64; 3], cam: &CameraModel, light: [f64; 3], albedo: [u8; 3]) -> Self {
        let r = block.rotation_matrix();
        let rel = [-block.position[0], -block.position[1], cam.height - block.position[2]];
        let rt =
            |v: [f64; 3]| -> [f64; 3] { std::array::from_fn(|k| r[0][k] * v[0] + r[1][k] * v[1] + r[2][k] * v[2]) };
        let face_rgb = std::array::from_fn(|f| {
            let axis = f / 2;
            let sign = if f % 2 == 0 { 1.0 } else { -1.0 };
            let n = [sign * r[0][axis], sign * r[1][axis], sign * r[2][axis]];
            shade(albedo, n, light).map(f64::from)
        });
        Self {
            origin: rt(rel),
            base: rt([0.0, 0.0, -1.0]),
            ex: rt([1.0, 0.0, 0.0]),
            ey: rt([0.0, 1.0, 0.0]),
            half: size.map(|s| s / 2.0),
            face_rgb,
        }
    }

    /// Where the block can appear: the pixel rectangle [c0, c1) x [r0, r1) that holds the
    /// projection of its eight corners, clamped to the image, and the silhouette (their convex
    /// hull); the whole image and no silhouette when a corner is at or above the camera; `None`
    /// when the rectangle is empty.
    pub(crate) fn footprint(cam: &CameraModel, block: &BlockPose, size: [f64; 3]) -> Option<Footprint> {
        let (w, h) = (f64::from(cam.width), f64::from(cam.height_px));
        let mut uv = [[0.0f64; 2]; 8];
        for (p, c) in uv.iter_mut().zip(block.corners(size)) {
            match cam.project(c) {
                Some(q) if cam.height - c[2] > 1e-6 => *p = q,
                _ => {
                    let (c1, r1) = (cam.width as usize, cam.height_px as usize);
                    return Some(Footprint { c0: 0, c1, r0: 0, r1, edges: [[0.0; 3]; 8], n_edges: 0 });
                }
            }
        }
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &uv {
            u0 = u0.min(p[0]);
            u1 = u1.max(p[0]);
            v0 = v0.min(p[1]);
            v1 = v1.max(p[1]);
        }
        let c0 = u0.floor().clamp(0.0, w) as usize;
        let c1 = u1.ceil().clamp(0.0, w) as usize;
        let r0 = v0.floor().clamp(0.0, h) as usize;
        let r1 = v1.ceil().clamp(0.0, h) as usize;
        let (edges, n_edges) = silhouette_edges(&uv);
        (c0 < c1 && r0 < r1).then_some(Footprint { c0, c1, r0, r1, edges, n_edges })
    }

    /// Slab test of the ray (dx, dy, -1) from the camera: the ray parameter (= z-depth, metres)
    /// at entry, the entry face index (+x, -x, +y, -y, +z, -z) and the block-frame entry point.
    #[inline]
    pub(crate) fn hit(&self, dx: f64, dy: f64) -> Option<(f64, usize, [f64; 3])> {
        let d: [f64; 3] = std::array::from_fn(|k| self.base[k] + dx * self.ex[k] + dy * self.ey[k]);
        let (mut tmin, mut tmax, mut face) = (f64::MIN, f64::MAX, 0usize);
        for k in 0..3 {
            let (o, h) = (self.origin[k], self.half[k]);
            if d[k].abs() < 1e-15 {
                if o.abs() > h {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / d[k];
            let (ta, tb) = ((-h - o) * inv, (h - o) * inv);
            let (lo, hi) = if ta < tb { (ta, tb) } else { (tb, ta) };
            if lo > tmin {
                tmin = lo;
                // Entering through the face that looks against the ray.
                face = 2 * k + usize::from(d[k] > 0.0);
            }
            tmax = tmax.min(hi);
            if tmin > tmax {
                return None;
            }
        }
        if tmin <= 0.0 {
            return None;
        }
        let p = std::array::from_fn(|k| self.origin[k] + tmin * d[k]);
        Some((tmin, face, p))
    }

    pub(crate) fn colour(&self, face: usize, p: [f64; 3], grain: &Grain) -> [f64; 3] {
        let g = grain.factor(p);
        self.face_rgb[face].map(|c| c * g)
    }
}

/// Errors when the camera cannot see the block for where it is: wholly below the floor, wholly
/// at or above the camera's optical centre, or around the camera (see the [`render`](crate::render) docs).
pub(crate) fn check_visible(cam: &CameraModel, block: &BlockPose, size: [f64; 3], caster: &BoxCaster) -> Result<()> {
    let corners = block.corners(size);
    let top = corners.iter().map(|c| c[2]).fold(f64::NEG_INFINITY, f64::max);
    let bottom = corners.iter().map(|c| c[2]).fold(f64::INFINITY, f64::min);
    if top.is_nan() || top <= 0.0 {
        return Err(out_of_range(
            "block top (highest corner z, m)",
            top,
            "above the floor at z = 0: a block wholly below the floor is hidden by it",
        ));
    }
    if bottom.is_nan() || bottom >= cam.height {
        return Err(out_of_range(
            "block bottom (lowest corner z, m)",
            bottom,
            &format!("below the camera at {} m: the camera sees nothing at or above itself", cam.height),
        ));
    }
    if caster.origin.iter().zip(&caster.half).all(|(o, h)| o.abs() <= *h) {
        return Err(SceneError::CameraInBlock { position: block.position, size, camera_height: cam.height });
    }
    Ok(())
}

/// The pixels a block can cover (see [`BoxCaster::footprint`]).
pub(crate) struct Footprint {
    pub(crate) c0: usize,
    pub(crate) c1: usize,
    pub(crate) r0: usize,
    pub(crate) r1: usize,
    /// Edge lines (a, b, c) of the convex silhouette with a u + b v + c the signed distance in
    /// pixels, positive outside; the first `n_edges` are used (none when unknown).
    edges: [[f64; 3]; 8],
    n_edges: usize,
}

impl Footprint {
    /// Whether pixel (col, row) lies wholly outside the silhouette: its centre is farther than
    /// half a pixel diagonal outside one edge line.
    #[inline]
    pub(crate) fn misses(&self, col: usize, row: usize) -> bool {
        let (u, v) = (col as f64 + 0.5, row as f64 + 0.5);
        self.edges[..self.n_edges].iter().any(|e| e[0] * u + e[1] * v + e[2] > std::f64::consts::FRAC_1_SQRT_2 + 1e-9)
    }
}
