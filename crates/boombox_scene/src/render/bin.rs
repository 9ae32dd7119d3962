//! The static part of the scene, the bin: its floor, the inner faces of its walls and the table
//! past the rim, Lambert-shaded, and the camera rays that see them.

use boombox_core::{BoxGeometry, CameraModel};

use crate::render::config::RenderConfig;

/// Ambient term of the shading.
const AMBIENT: f32 = 0.35;
/// Diffuse weight of the shading.
const DIFFUSE: f32 = 0.65;

/// Euclidean length of `v`.
pub(crate) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// `light_direction` scaled to unit length (the config is validated: its norm is non-zero).
pub(crate) fn unit_light(config: &RenderConfig) -> [f64; 3] {
    let n = norm(config.light_direction);
    config.light_direction.map(|c| c / n)
}

/// Lambertian shading with an ambient term: albedo x (0.35 + 0.65 max(0, n . l)).
pub(crate) fn shade(albedo: [u8; 3], normal: [f64; 3], light: [f64; 3]) -> [f32; 3] {
    let ndotl = (normal[0] * light[0] + normal[1] * light[1] + normal[2] * light[2]).max(0.0) as f32;
    let k = AMBIENT + DIFFUSE * ndotl;
    albedo.map(|a| f32::from(a) * k)
}

/// The shaded colour of the floor (linear 0-255 floats; its normal is +z).
pub(crate) fn floor_rgb(config: &RenderConfig) -> [f32; 3] {
    shade(config.floor_albedo, [0.0, 0.0, 1.0], unit_light(config))
}

/// The z-depth of the floor from `camera`, mm.
pub(crate) fn floor_depth_mm(camera: &CameraModel) -> f32 {
    (camera.height * 1000.0) as f32
}

/// The static part of the scene: the camera, the bin and their shading.
#[derive(Debug, Clone)]
pub(crate) struct Bin {
    pub(crate) camera: CameraModel,
    half_length: f64,
    half_width: f64,
    wall_height: f64,
    pub(crate) floor_rgb: [f32; 3],
    /// Shaded wall colours: the walls at -x, +x, -y, +y (inner faces).
    wall_rgb: [[f32; 3]; 4],
}

impl Bin {
    pub(crate) fn new(camera: &CameraModel, geometry: &BoxGeometry, config: &RenderConfig) -> Self {
        let l = unit_light(config);
        let fa = config.floor_albedo;
        Self {
            camera: *camera,
            half_length: geometry.length / 2.0,
            half_width: geometry.width / 2.0,
            wall_height: geometry.height,
            floor_rgb: floor_rgb(config),
            wall_rgb: [
                shade(fa, [1.0, 0.0, 0.0], l),
                shade(fa, [-1.0, 0.0, 0.0], l),
                shade(fa, [0.0, 1.0, 0.0], l),
                shade(fa, [0.0, -1.0, 0.0], l),
            ],
        }
    }

    /// Colour and z-depth (metres) of the bin along the ray with direction (dx, dy, -1).
    pub(crate) fn sample(&self, dx: f64, dy: f64) -> ([f32; 3], f64) {
        let h = self.camera.height;
        let (x, y) = (dx * h, dy * h);
        if x.abs() <= self.half_length && y.abs() <= self.half_width {
            return (self.floor_rgb, h);
        }
        // The ray left the floor's footprint: it may meet a wall's inner face first.
        let mut best: Option<([f32; 3], f64)> = None;
        if dx != 0.0 {
            let t = self.half_length / dx.abs();
            let z = h - t;
            if (0.0..=self.wall_height).contains(&z) && (dy * t).abs() <= self.half_width {
                best = Some((self.wall_rgb[if dx < 0.0 { 0 } else { 1 }], t));
            }
        }
        if dy != 0.0 {
            let t = self.half_width / dy.abs();
            let z = h - t;
            if (0.0..=self.wall_height).contains(&z)
                && (dx * t).abs() <= self.half_length
                && best.is_none_or(|(_, tb)| t < tb)
            {
                best = Some((self.wall_rgb[if dy < 0.0 { 2 } else { 3 }], t));
            }
        }
        // Past the rim: the table around the bin, at floor level, in the floor's colour.
        best.unwrap_or((self.floor_rgb, h))
    }

    /// Direction components (dx, dy) of the ray through image point (u, v).
    #[inline]
    pub(crate) fn ray(&self, u: f64, v: f64) -> (f64, f64) {
        ((u - self.camera.cx) / self.camera.fx, -(v - self.camera.cy) / self.camera.fy)
    }

    /// Whether the whole footprint of pixel (col, row) on the floor plane lies on the floor.
    pub(crate) fn pixel_on_floor(&self, col: usize, row: usize) -> bool {
        let h = self.camera.height;
        let (x0, y0) = self.ray(col as f64, row as f64);
        let (x1, y1) = self.ray(col as f64 + 1.0, row as f64 + 1.0);
        let within = |d: f64, half: f64| (d * h).abs() <= half;
        within(x0, self.half_length)
            && within(x1, self.half_length)
            && within(y0, self.half_width)
            && within(y1, self.half_width)
    }

    /// The empty bin: colour (linear 0-255 floats, `h x w x 3`) and z-depth (mm, `h x w`), each
    /// pixel not wholly on the floor averaged over `supersampling^2` rays.
    pub(crate) fn background(&self, supersampling: u32) -> (Vec<f32>, Vec<f32>) {
        let (w, h) = (self.camera.width as usize, self.camera.height_px as usize);
        let ss = supersampling as usize;
        let inv = 1.0 / (ss * ss) as f64;
        let mut bg_rgb = vec![0.0f32; w * h * 3];
        let mut bg_depth = vec![0.0f32; w * h];
        let floor_depth = floor_depth_mm(&self.camera);
        for row in 0..h {
            for col in 0..w {
                let i = row * w + col;
                if self.pixel_on_floor(col, row) {
                    bg_rgb[3 * i..3 * i + 3].copy_from_slice(&self.floor_rgb);
                    bg_depth[i] = floor_depth;
                    continue;
                }
                let (mut acc, mut depth) = ([0.0f64; 3], 0.0f64);
                for sj in 0..ss {
                    for si in 0..ss {
                        let u = col as f64 + (si as f64 + 0.5) / ss as f64;
                        let v = row as f64 + (sj as f64 + 0.5) / ss as f64;
                        let (dx, dy) = self.ray(u, v);
                        let (c, t) = self.sample(dx, dy);
                        for k in 0..3 {
                            acc[k] += f64::from(c[k]);
                        }
                        depth += t;
                    }
                }
                for k in 0..3 {
                    bg_rgb[3 * i + k] = (acc[k] * inv) as f32;
                }
                bg_depth[i] = (depth * inv * 1000.0) as f32;
            }
        }
        (bg_rgb, bg_depth)
    }
}
