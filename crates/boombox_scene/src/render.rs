//! Ray-cast rendering of one cuboid block in the bin, seen by the top-down [`CameraModel`].
//!
//! Every pixel is sampled by `supersampling x supersampling` rays from the camera's optical centre
//! through a regular grid of points inside the pixel. A ray meets the block by the slab test
//! against the block's oriented box; the face it enters through is, by construction, a face that
//! looks at the camera (the back faces are never the first hit). Rays that miss the block land on
//! the floor, on a wall's inner face, or, past the rim, on the table at floor level (the default
//! camera sees only the floor). Shading is Lambertian with an ambient term and no shadows:
//! RGB = albedo x (0.35 + 0.65 max(0, n . l)).
//!
//! Depth is the z-depth from the camera in millimetres, `camera.height - z` of the surface hit,
//! which is what a depth camera's depth image holds (not the Euclidean ray length): the empty
//! floor reads `1000 x camera.height` everywhere, 420 mm for the default camera, and the top of a
//! lying 2.5 cm cube 395 mm. A depth of 0.0 is a hole (no reading), as depth cameras report it.
//!
//! Only the pixels inside the projected bounding rectangle of the block's eight corners are ray
//! cast against the block; the rest take the precomputed background.
//!
//! Where a block may be. A block is drawn as the camera would see it wherever it is between the
//! floor and the camera, also one that is physically impossible (sunk into the floor, through a
//! wall or hovering): the floor hides what lies below it, and walls do not hide the block (from
//! above, the camera looks over them), and a block reaching above the camera is drawn as far as it
//! is below it. A block that the camera cannot see at all is an error, never an empty image: one
//! wholly below the floor, one wholly at or above the camera, one around the camera, and one that
//! none of the camera's rays meets (outside its view, or smaller than the ray spacing).

use boombox_core::{BlockPose, BoxGeometry, CameraModel};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SceneError, out_of_range};

/// Ambient term of the shading.
const AMBIENT: f32 = 0.35;
/// Diffuse weight of the shading.
const DIFFUSE: f32 = 0.65;

/// How a scene is rendered: surface colours, light, supersampling and the sensor's imperfections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Albedo of the wood, sRGB 0-255.
    pub wood_albedo: [u8; 3],
    /// Relative amplitude of the wood grain (0 = none): the albedo is scaled by 1 +- this.
    pub grain_amplitude: f64,
    /// Spacing of the grain lines across the block's long axis, millimetres.
    pub grain_period_mm: f64,
    /// Albedo of the floor and walls, sRGB 0-255; keep it grey so a colour threshold separates
    /// the wood from it.
    pub floor_albedo: [u8; 3],
    /// Direction towards the light in the box frame (any non-zero length).
    pub light_direction: [f64; 3],
    /// Rays per pixel along each image axis (4 gives 16 rays per pixel), 1 to 16.
    pub supersampling: u32,
    /// Per-image brightness factor drawn from U(1 - j, 1 + j); 0 turns it off.
    pub brightness_jitter: f64,
    /// Standard deviation of the per-pixel, per-channel Gaussian noise, in 8-bit levels.
    pub rgb_noise_sigma: f64,
    /// Standard deviation of the Gaussian blur of the RGB image, pixels; 0 turns it off.
    pub blur_sigma_px: f64,
    /// Standard deviation of the Gaussian depth noise, millimetres.
    pub depth_noise_mm: f64,
    /// Probability that a pixel on the block's outline (partly covered) reads as a hole (0.0).
    pub edge_hole_probability: f64,
}

impl Default for RenderConfig {
    /// Wood (185, 140, 90) with faint grain on a light grey floor, light from above and a little
    /// towards -x/+y, 4 x 4 rays per pixel, +-10 % brightness, sigma 2/255 noise, a slight blur
    /// (sigma 0.5 px), 0.7 mm depth noise and holes on half the outline pixels.
    fn default() -> Self {
        Self {
            wood_albedo: [185, 140, 90],
            grain_amplitude: 0.05,
            grain_period_mm: 3.0,
            floor_albedo: [206, 206, 202],
            light_direction: [-0.3, 0.4, 1.0],
            supersampling: 4,
            brightness_jitter: 0.10,
            rgb_noise_sigma: 2.0,
            blur_sigma_px: 0.5,
            depth_noise_mm: 0.7,
            edge_hole_probability: 0.5,
        }
    }
}

impl RenderConfig {
    /// The default scene without any sensor imperfection: no brightness jitter, no RGB noise, no
    /// blur, no depth noise and no holes. The grain (part of the surface, not of the sensor) stays.
    pub fn noise_free() -> Self {
        Self {
            brightness_jitter: 0.0,
            rgb_noise_sigma: 0.0,
            blur_sigma_px: 0.0,
            depth_noise_mm: 0.0,
            edge_hole_probability: 0.0,
            ..Self::default()
        }
    }

    /// Checks every value; the error names the field, its value and the range it must lie in.
    pub fn validate(&self) -> Result<()> {
        let in_range = |field: &'static str, v: f64, lo: f64, hi: f64, expected: &str| {
            if v.is_finite() && v >= lo && v < hi { Ok(()) } else { Err(out_of_range(field, v, expected)) }
        };
        in_range("grain_amplitude", self.grain_amplitude, 0.0, 1.0, "0 <= value < 1")?;
        if !(self.grain_period_mm.is_finite() && self.grain_period_mm > 0.0) {
            return Err(out_of_range("grain_period_mm", self.grain_period_mm, "a finite value > 0"));
        }
        let n = norm(self.light_direction);
        if !(n.is_finite() && n > 0.0) {
            return Err(out_of_range("light_direction (norm)", n, "a finite non-zero vector"));
        }
        if !(1..=16).contains(&self.supersampling) {
            return Err(out_of_range("supersampling", f64::from(self.supersampling), "1 to 16"));
        }
        in_range("brightness_jitter", self.brightness_jitter, 0.0, 1.0, "0 <= value < 1")?;
        in_range("rgb_noise_sigma", self.rgb_noise_sigma, 0.0, 256.0, "0 <= value < 256 (8-bit levels)")?;
        in_range("blur_sigma_px", self.blur_sigma_px, 0.0, 16.0, "0 <= value < 16 pixels")?;
        in_range("depth_noise_mm", self.depth_noise_mm, 0.0, 1000.0, "0 <= value < 1000 mm")?;
        if !(self.edge_hole_probability.is_finite() && (0.0..=1.0).contains(&self.edge_hole_probability)) {
            return Err(out_of_range("edge_hole_probability", self.edge_hole_probability, "0 <= value <= 1"));
        }
        Ok(())
    }
}

/// One rendered view: colour, depth, the block's mask and its exact-ish coverage, all row-major
/// with row 0 at the +y wall (see [`CameraModel`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rendered {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// sRGB colour, `height x width x 3` bytes.
    pub rgb: Vec<u8>,
    /// z-depth from the camera (camera height - z of the surface) in millimetres, `height x
    /// width`; 0.0 marks a hole.
    pub depth_mm: Vec<f32>,
    /// 1 where at least half of the pixel's rays hit the block, else 0.
    pub mask: Vec<u8>,
    /// Fraction of the pixel's rays that hit the block, in steps of 1 / supersampling^2.
    pub coverage: Vec<f32>,
}

/// The empty bin as the camera sees it, noise-free: what a model bundle stores as its background.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Background {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// sRGB colour, `height x width x 3` bytes.
    pub rgb: Vec<u8>,
    /// z-depth from the camera in millimetres, `height x width`.
    pub depth_mm: Vec<f32>,
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn shade(albedo: [u8; 3], normal: [f64; 3], light: [f64; 3]) -> [f32; 3] {
    let ndotl = (normal[0] * light[0] + normal[1] * light[1] + normal[2] * light[2]).max(0.0) as f32;
    let k = AMBIENT + DIFFUSE * ndotl;
    albedo.map(|a| f32::from(a) * k)
}

/// The static part of the scene: the camera, the bin and their shading.
#[derive(Debug, Clone)]
struct Bin {
    camera: CameraModel,
    half_length: f64,
    half_width: f64,
    wall_height: f64,
    floor_rgb: [f32; 3],
    /// Shaded wall colours: the walls at -x, +x, -y, +y (inner faces).
    wall_rgb: [[f32; 3]; 4],
}

impl Bin {
    fn new(camera: &CameraModel, geometry: &BoxGeometry, config: &RenderConfig) -> Self {
        let n = norm(config.light_direction);
        let l = config.light_direction.map(|c| c / n);
        let fa = config.floor_albedo;
        Self {
            camera: *camera,
            half_length: geometry.length / 2.0,
            half_width: geometry.width / 2.0,
            wall_height: geometry.height,
            floor_rgb: shade(fa, [0.0, 0.0, 1.0], l),
            wall_rgb: [
                shade(fa, [1.0, 0.0, 0.0], l),
                shade(fa, [-1.0, 0.0, 0.0], l),
                shade(fa, [0.0, 1.0, 0.0], l),
                shade(fa, [0.0, -1.0, 0.0], l),
            ],
        }
    }

    /// Colour and z-depth (metres) of the bin along the ray with direction (dx, dy, -1).
    fn sample(&self, dx: f64, dy: f64) -> ([f32; 3], f64) {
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
    fn ray(&self, u: f64, v: f64) -> (f64, f64) {
        ((u - self.camera.cx) / self.camera.fx, -(v - self.camera.cy) / self.camera.fy)
    }

    /// Whether the whole footprint of pixel (col, row) on the floor plane lies on the floor.
    fn pixel_on_floor(&self, col: usize, row: usize) -> bool {
        let h = self.camera.height;
        let (x0, y0) = self.ray(col as f64, row as f64);
        let (x1, y1) = self.ray(col as f64 + 1.0, row as f64 + 1.0);
        let within = |d: f64, half: f64| (d * h).abs() <= half;
        within(x0, self.half_length)
            && within(x1, self.half_length)
            && within(y0, self.half_width)
            && within(y1, self.half_width)
    }
}

/// A renderer for one camera, bin and config: validates them once, precomputes the background
/// and keeps scratch buffers, so that rendering many scenes allocates nothing after the first.
#[derive(Debug, Clone)]
pub struct Renderer {
    config: RenderConfig,
    bin: Bin,
    light: [f64; 3],
    /// Background colour in linear 0-255 floats, `h x w x 3`.
    bg_rgb: Vec<f32>,
    /// Background depth in mm.
    bg_depth: Vec<f32>,
    /// Scratch: the image in floats before blur and quantisation.
    work: Vec<f32>,
    /// Scratch: the blur's intermediate.
    blur_tmp: Vec<f32>,
    /// Blur kernel (one side, centre first).
    kernel: Vec<f32>,
    grain_tables: GrainTables,
}

impl Renderer {
    /// Validates the camera, geometry and config, and renders the background.
    pub fn new(camera: &CameraModel, geometry: &BoxGeometry, config: &RenderConfig) -> Result<Self> {
        camera.validate()?;
        geometry.validate()?;
        config.validate()?;
        let bin = Bin::new(camera, geometry, config);
        let n = norm(config.light_direction);
        let light = config.light_direction.map(|c| c / n);
        let (w, h) = (camera.width as usize, camera.height_px as usize);
        let ss = config.supersampling as usize;
        let inv = 1.0 / (ss * ss) as f64;
        let mut bg_rgb = vec![0.0f32; w * h * 3];
        let mut bg_depth = vec![0.0f32; w * h];
        let floor_depth = (camera.height * 1000.0) as f32;
        for row in 0..h {
            for col in 0..w {
                let i = row * w + col;
                if bin.pixel_on_floor(col, row) {
                    bg_rgb[3 * i..3 * i + 3].copy_from_slice(&bin.floor_rgb);
                    bg_depth[i] = floor_depth;
                    continue;
                }
                let (mut acc, mut depth) = ([0.0f64; 3], 0.0f64);
                for sj in 0..ss {
                    for si in 0..ss {
                        let u = col as f64 + (si as f64 + 0.5) / ss as f64;
                        let v = row as f64 + (sj as f64 + 0.5) / ss as f64;
                        let (dx, dy) = bin.ray(u, v);
                        let (c, t) = bin.sample(dx, dy);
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
        let kernel = gaussian_kernel(config.blur_sigma_px);
        Ok(Self {
            config: config.clone(),
            bin,
            light,
            bg_rgb,
            bg_depth,
            work: vec![0.0; w * h * 3],
            blur_tmp: vec![0.0; w * h * 3],
            kernel,
            grain_tables: GrainTables::new(),
        })
    }

    /// The camera this renderer draws for.
    pub fn camera(&self) -> &CameraModel {
        &self.bin.camera
    }

    /// The config this renderer uses.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// The empty bin, noise-free (no jitter, noise or blur, whatever the config says).
    pub fn background(&self) -> Background {
        Background {
            width: self.bin.camera.width,
            height: self.bin.camera.height_px,
            rgb: self.bg_rgb.iter().map(|&c| quantize(c)).collect(),
            depth_mm: self.bg_depth.clone(),
        }
    }

    /// Renders `block` of `size` (x, y, z extents, metres) into a new [`Rendered`].
    pub fn render<R: Rng + ?Sized>(&mut self, block: &BlockPose, size: [f64; 3], rng: &mut R) -> Result<Rendered> {
        let mut out = Rendered::default();
        self.render_into(block, size, rng, &mut out)?;
        Ok(out)
    }

    /// Renders `block` of `size` into `out`, reusing its buffers (resized to the camera's image).
    ///
    /// The random draws, in order: the brightness factor, three grain phases, the RGB noise
    /// (pixel by pixel, channel by channel), then per pixel the depth noise and the hole draw;
    /// a draw whose config value is 0 is skipped. The same RNG state gives the same image, bit
    /// for bit.
    pub fn render_into<R: Rng + ?Sized>(
        &mut self,
        block: &BlockPose,
        size: [f64; 3],
        rng: &mut R,
        out: &mut Rendered,
    ) -> Result<()> {
        block.validate()?;
        for (field, v) in [("size.x", size[0]), ("size.y", size[1]), ("size.z", size[2])] {
            if !(v.is_finite() && v > 0.0) {
                return Err(out_of_range(field, v, "a finite block extent > 0 m"));
            }
        }
        let cam = self.bin.camera;
        let (w, h) = (cam.width as usize, cam.height_px as usize);
        let npx = w * h;
        out.width = cam.width;
        out.height = cam.height_px;
        out.rgb.resize(npx * 3, 0);
        out.depth_mm.clear();
        out.depth_mm.extend_from_slice(&self.bg_depth);
        out.mask.clear();
        out.mask.resize(npx, 0);
        out.coverage.clear();
        out.coverage.resize(npx, 0.0);
        self.work.copy_from_slice(&self.bg_rgb);

        let cfg = &self.config;
        let brightness = if cfg.brightness_jitter > 0.0 {
            1.0 + cfg.brightness_jitter * (2.0 * rng.random::<f64>() - 1.0)
        } else {
            1.0
        } as f32;
        let grain = Grain::new(cfg, &self.grain_tables, rng);

        let caster = BoxCaster::new(block, size, &cam, self.light, cfg.wood_albedo);
        check_visible(&cam, block, size, &caster)?;
        let mut seen = false;
        if let Some(fp) = BoxCaster::footprint(&cam, block, size) {
            let ss = cfg.supersampling as usize;
            let n_rays = (ss * ss) as f64;
            let step = 1.0 / ss as f64;
            for row in fp.r0..fp.r1 {
                for col in fp.c0..fp.c1 {
                    if fp.misses(col, row) {
                        continue;
                    }
                    let (mut acc, mut depth, mut hits) = ([0.0f64; 3], 0.0f64, 0usize);
                    for sj in 0..ss {
                        let v = row as f64 + (sj as f64 + 0.5) * step;
                        for si in 0..ss {
                            let u = col as f64 + (si as f64 + 0.5) * step;
                            let (dx, dy) = self.bin.ray(u, v);
                            let (c, t) = match caster.hit(dx, dy) {
                                Some((t, face, p)) if t < self.bin.camera.height => {
                                    hits += 1;
                                    (caster.colour(face, p, &grain), t)
                                }
                                _ => {
                                    let (c, t) = self.bin.sample(dx, dy);
                                    ([f64::from(c[0]), f64::from(c[1]), f64::from(c[2])], t)
                                }
                            };
                            for k in 0..3 {
                                acc[k] += c[k];
                            }
                            depth += t;
                        }
                    }
                    if hits == 0 {
                        continue;
                    }
                    seen = true;
                    let i = row * w + col;
                    for k in 0..3 {
                        self.work[3 * i + k] = (acc[k] / n_rays) as f32;
                    }
                    out.depth_mm[i] = (depth / n_rays * 1000.0) as f32;
                    let cov = hits as f64 / n_rays;
                    out.coverage[i] = cov as f32;
                    out.mask[i] = u8::from(cov >= 0.5);
                }
            }
        }

        if !seen {
            return Err(SceneError::OutOfView { position: block.position, size, rays_per_px: n_rays_per_px(cfg) });
        }
        if self.kernel.len() > 1 {
            blur(&mut self.work, &mut self.blur_tmp, w, h, &self.kernel);
        }
        let sigma = cfg.rgb_noise_sigma as f32;
        let mut normals = NormalPairs::default();
        for (dst, &c) in out.rgb.iter_mut().zip(&self.work) {
            let noise = if sigma > 0.0 { sigma * normals.next(rng) } else { 0.0 };
            *dst = quantize(c * brightness + noise);
        }
        let (dsig, p_hole) = (cfg.depth_noise_mm as f32, cfg.edge_hole_probability as f32);
        if dsig > 0.0 || p_hole > 0.0 {
            for i in 0..npx {
                if dsig > 0.0 {
                    out.depth_mm[i] += dsig * normals.next(rng);
                }
                let edge = out.coverage[i] > 0.0 && out.coverage[i] < 1.0;
                if p_hole > 0.0 && edge && rng.random::<f32>() < p_hole {
                    out.depth_mm[i] = 0.0;
                }
            }
        }
        Ok(())
    }
}

fn n_rays_per_px(cfg: &RenderConfig) -> u32 {
    cfg.supersampling * cfg.supersampling
}

fn quantize(c: f32) -> u8 {
    // Round half up; the float-to-int `as` truncates, and saturates (NaN cannot occur here).
    (c.clamp(0.0, 255.0) + 0.5) as u8
}

/// Standard normal draws by the Box-Muller transform, two per pair of uniforms.
#[derive(Default)]
struct NormalPairs {
    spare: Option<f32>,
}

impl NormalPairs {
    fn next<R: Rng + ?Sized>(&mut self, rng: &mut R) -> f32 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1] so that ln is finite.
        let u1 = 1.0 - rng.random::<f32>();
        let u2 = rng.random::<f32>();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Normalised one-sided Gaussian kernel (centre first); `[1.0]` when sigma is 0.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 {
        return vec![1.0];
    }
    let radius = (3.0 * sigma).ceil().max(1.0) as usize;
    let mut k: Vec<f64> = (0..=radius).map(|i| (-(i as f64).powi(2) / (2.0 * sigma * sigma)).exp()).collect();
    let total = k[0] + 2.0 * k[1..].iter().sum::<f64>();
    for v in &mut k {
        *v /= total;
    }
    k.into_iter().map(|v| v as f32).collect()
}

/// Separable Gaussian blur of an interleaved RGB float image in place, edges clamped.
fn blur(img: &mut [f32], tmp: &mut [f32], w: usize, h: usize, kernel: &[f32]) {
    let r = kernel.len() - 1;
    let stride = 3 * w;
    // Horizontal: img -> tmp, row by row.
    for (src, dst) in img.chunks_exact(stride).zip(tmp.chunks_exact_mut(stride)) {
        for col in 0..w {
            for ch in 0..3 {
                let at = |c: isize| src[3 * c.clamp(0, w as isize - 1) as usize + ch];
                let mut acc = kernel[0] * src[3 * col + ch];
                for (k, &wk) in kernel.iter().enumerate().skip(1) {
                    acc += wk * (at(col as isize - k as isize) + at(col as isize + k as isize));
                }
                dst[3 * col + ch] = acc;
            }
        }
    }
    // Vertical: tmp -> img, whole rows at a time.
    for row in 0..h {
        let dst = &mut img[row * stride..(row + 1) * stride];
        let centre = &tmp[row * stride..(row + 1) * stride];
        for (d, &c) in dst.iter_mut().zip(centre) {
            *d = kernel[0] * c;
        }
        for (k, &wk) in kernel.iter().enumerate().skip(1).take(r) {
            let up = row.saturating_sub(k);
            let down = (row + k).min(h - 1);
            let (a, b) = (&tmp[up * stride..(up + 1) * stride], &tmp[down * stride..(down + 1) * stride]);
            for ((d, &x), &y) in dst.iter_mut().zip(a).zip(b) {
                *d += wk * (x + y);
            }
        }
    }
}

/// Entries per period of the grain's lookup tables.
const LUT_SIZE: usize = 1024;

/// Lookup tables for the grain: one period of the grain profile and of a sine, with one extra
/// entry so that linear interpolation needs no wrap-around.
#[derive(Debug, Clone)]
struct GrainTables {
    profile: Vec<f32>,
    sine: Vec<f32>,
}

impl GrainTables {
    fn new() -> Self {
        let tau = std::f64::consts::TAU;
        let at = |i: usize| i as f64 / LUT_SIZE as f64;
        Self {
            profile: (0..=LUT_SIZE)
                .map(|i| (0.75 * (tau * at(i)).sin() + 0.25 * (tau * 3.0 * at(i) + 1.0).sin()) as f32)
                .collect(),
            sine: (0..=LUT_SIZE).map(|i| (tau * at(i)).sin() as f32).collect(),
        }
    }

    /// Linear interpolation in a table of period 1 at `s` (any real).
    #[inline]
    fn lookup(table: &[f32], s: f64) -> f64 {
        // Fractional part without a libm call (`as` truncates towards zero).
        let mut frac = s - (s as i64) as f64;
        if frac < 0.0 {
            frac += 1.0;
        }
        let x = frac * LUT_SIZE as f64;
        let i = (x as usize).min(LUT_SIZE - 1);
        let f = x - i as f64;
        let (a, b) = (f64::from(table[i]), f64::from(table[i + 1]));
        a + (b - a) * f
    }
}

/// The wood grain: lines along the block's x axis, gently wavy, as an albedo factor.
struct Grain<'a> {
    tables: &'a GrainTables,
    amplitude: f64,
    /// Cycles per metre across the grain.
    freq: f64,
    /// Direction of the across-grain coordinate in the block's (y, z) plane.
    across: (f64, f64),
    phase: f64,
    wobble_phase: f64,
}

impl<'a> Grain<'a> {
    fn new<R: Rng + ?Sized>(cfg: &RenderConfig, tables: &'a GrainTables, rng: &mut R) -> Self {
        let angle = std::f64::consts::TAU * rng.random::<f64>();
        let phase = rng.random::<f64>();
        let wobble_phase = rng.random::<f64>();
        Self {
            tables,
            amplitude: cfg.grain_amplitude,
            freq: 1000.0 / cfg.grain_period_mm,
            across: (angle.cos(), angle.sin()),
            phase,
            wobble_phase,
        }
    }

    /// Albedo factor at block-frame point p.
    #[inline]
    fn factor(&self, p: [f64; 3]) -> f64 {
        if self.amplitude == 0.0 {
            return 1.0;
        }
        // A wobble of 0.4 cycles every 4.2 cm along the grain.
        let wobble = 0.4 * GrainTables::lookup(&self.tables.sine, p[0] * 24.0 + self.wobble_phase);
        let s = (p[1] * self.across.0 + p[2] * self.across.1) * self.freq + wobble + self.phase;
        1.0 + self.amplitude * GrainTables::lookup(&self.tables.profile, s)
    }
}

/// The block as an oriented box in camera-centred terms, ready for many rays.
struct BoxCaster {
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
    fn new(block: &BlockPose, size: [f64; 3], cam: &CameraModel, light: [f64; 3], albedo: [u8; 3]) -> Self {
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
    fn footprint(cam: &CameraModel, block: &BlockPose, size: [f64; 3]) -> Option<Footprint> {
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
    fn hit(&self, dx: f64, dy: f64) -> Option<(f64, usize, [f64; 3])> {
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

    fn colour(&self, face: usize, p: [f64; 3], grain: &Grain) -> [f64; 3] {
        let g = grain.factor(p);
        self.face_rgb[face].map(|c| c * g)
    }
}

/// Errors when the camera cannot see the block for where it is: wholly below the floor, wholly
/// at or above the camera's optical centre, or around the camera (see the module docs).
fn check_visible(cam: &CameraModel, block: &BlockPose, size: [f64; 3], caster: &BoxCaster) -> Result<()> {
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
struct Footprint {
    c0: usize,
    c1: usize,
    r0: usize,
    r1: usize,
    /// Edge lines (a, b, c) of the convex silhouette with a u + b v + c the signed distance in
    /// pixels, positive outside; the first `n_edges` are used (none when unknown).
    edges: [[f64; 3]; 8],
    n_edges: usize,
}

impl Footprint {
    /// Whether pixel (col, row) lies wholly outside the silhouette: its centre is farther than
    /// half a pixel diagonal outside one edge line.
    #[inline]
    fn misses(&self, col: usize, row: usize) -> bool {
        let (u, v) = (col as f64 + 0.5, row as f64 + 0.5);
        self.edges[..self.n_edges].iter().any(|e| e[0] * u + e[1] * v + e[2] > std::f64::consts::FRAC_1_SQRT_2 + 1e-9)
    }
}

/// Edge lines of the convex hull of the eight projected corners (Andrew's monotone chain), each
/// oriented so that the hull lies on its negative side; none for a degenerate hull. Fixed-size
/// arrays: no allocation.
fn silhouette_edges(points: &[[f64; 2]; 8]) -> ([[f64; 3]; 8], usize) {
    let mut pts = *points;
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull = [[0.0f64; 2]; 17];
    let mut len = 0usize;
    for pass in 0..2 {
        let start = len;
        for k in 0..8 {
            let p = if pass == 0 { pts[k] } else { pts[7 - k] };
            while len >= start + 2 && cross(hull[len - 2], hull[len - 1], p) <= 0.0 {
                len -= 1;
            }
            hull[len] = p;
            len += 1;
        }
        len -= 1;
    }
    let mut edges = [[0.0f64; 3]; 8];
    if len < 3 {
        return (edges, 0);
    }
    let hull = &hull[..len];
    let n = len as f64;
    let centroid = [hull.iter().map(|p| p[0]).sum::<f64>() / n, hull.iter().map(|p| p[1]).sum::<f64>() / n];
    let mut count = 0;
    for i in 0..len.min(8) {
        let (a, b) = (hull[i], hull[(i + 1) % len]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy);
        if l < 1e-12 {
            continue;
        }
        let (mut nu, mut nv) = (dy / l, -dx / l);
        let mut c = -(nu * a[0] + nv * a[1]);
        if nu * centroid[0] + nv * centroid[1] + c > 0.0 {
            (nu, nv, c) = (-nu, -nv, -c);
        }
        edges[count] = [nu, nv, c];
        count += 1;
    }
    (edges, count)
}

/// Renders one scene with a fresh [`Renderer`] (use a `Renderer` to render many).
pub fn render<R: Rng + ?Sized>(
    block: &BlockPose,
    size: [f64; 3],
    camera: &CameraModel,
    geometry: &BoxGeometry,
    config: &RenderConfig,
    rng: &mut R,
) -> Result<Rendered> {
    Renderer::new(camera, geometry, config)?.render(block, size, rng)
}

/// Renders one scene with a ChaCha8 generator seeded from `seed`: the same seed gives the same
/// image, bit for bit, on every platform.
pub fn render_seeded(
    block: &BlockPose,
    size: [f64; 3],
    camera: &CameraModel,
    geometry: &BoxGeometry,
    config: &RenderConfig,
    seed: u64,
) -> Result<Rendered> {
    render(block, size, camera, geometry, config, &mut ChaCha8Rng::seed_from_u64(seed))
}

/// The empty bin's colour and depth, noise-free (see [`Renderer::background`]).
pub fn background(camera: &CameraModel, geometry: &BoxGeometry, config: &RenderConfig) -> Result<Background> {
    Ok(Renderer::new(camera, geometry, config)?.background())
}
