//! The simulated camera: a clean render from `boombox_scene` plus the sensor's imperfections,
//! which are random and so belong to the simulator, not to the scene code the service uses.
//!
//! [`CameraNoiseConfig`] says how imperfect the camera is: a per-image brightness factor, Gaussian
//! noise on every colour value, a Gaussian blur, Gaussian depth noise and holes (depth 0.0) on the
//! block's outline. [`SimulatedCamera`] draws one image: the brightness factor, the grain's
//! placement on the block ([`GrainPhases`]), the clean render, then the blur of its
//! [`Renderer::radiance`], the colour noise and the depth noise and holes.
//!
//! ```
//! use boombox_core::{BlockPose, BoxGeometry, CameraModel, Shape};
//! use boombox_scene::RenderConfig;
//! use boombox_sim::{CameraNoiseConfig, camera_noise::render_seeded};
//!
//! let size = Shape::Cube.default_size();
//! let block = BlockPose::lying(0.0, 0.0, 0.3, size);
//! let (camera, bin) = (CameraModel::default(), BoxGeometry::default());
//! let noise = CameraNoiseConfig::default();
//! let image = render_seeded(&block, size, &camera, &bin, &RenderConfig::default(), &noise, 7)?;
//! assert_eq!(image.rgb.len(), 128 * 128 * 3);
//! # Ok::<(), boombox_sim::SimError>(())
//! ```

use boombox_core::{BlockPose, BoxGeometry, CameraModel};
use boombox_scene::{GrainPhases, RenderConfig, Rendered, Renderer, SceneError, quantize};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// The camera's imperfections, added to a clean render (the `[camera_noise]` table of a box).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraNoiseConfig {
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

impl Default for CameraNoiseConfig {
    /// +-10 % brightness, sigma 2/255 noise, a slight blur (sigma 0.5 px), 0.7 mm depth noise and
    /// holes on half the outline pixels.
    fn default() -> Self {
        Self {
            brightness_jitter: 0.10,
            rgb_noise_sigma: 2.0,
            blur_sigma_px: 0.5,
            depth_noise_mm: 0.7,
            edge_hole_probability: 0.5,
        }
    }
}

impl CameraNoiseConfig {
    /// A perfect camera: no brightness jitter, no colour noise, no blur, no depth noise, no holes.
    pub fn none() -> Self {
        Self {
            brightness_jitter: 0.0,
            rgb_noise_sigma: 0.0,
            blur_sigma_px: 0.0,
            depth_noise_mm: 0.0,
            edge_hole_probability: 0.0,
        }
    }

    /// Checks every value; the error names the field, its value and the range it must lie in.
    pub fn validate(&self) -> Result<()> {
        let check = |field: &'static str, v: f64, hi: f64, hi_closed: bool, unit: &str| {
            let ok = v.is_finite() && v >= 0.0 && if hi_closed { v <= hi } else { v < hi };
            if ok {
                Ok(())
            } else {
                let op = if hi_closed { "<=" } else { "<" };
                Err(invalid(field, format!("{v} is out of range: expected 0 <= value {op} {hi}{unit}")))
            }
        };
        check("brightness_jitter", self.brightness_jitter, 1.0, false, "")?;
        check("rgb_noise_sigma", self.rgb_noise_sigma, 256.0, false, " (8-bit levels)")?;
        check("blur_sigma_px", self.blur_sigma_px, 16.0, false, " pixels")?;
        check("depth_noise_mm", self.depth_noise_mm, 1000.0, false, " mm")?;
        check("edge_hole_probability", self.edge_hole_probability, 1.0, true, "")
    }
}

/// The noise model of one camera: the config, the blur kernel and scratch buffers, so that
/// applying it to many images allocates nothing after the first.
#[derive(Debug, Clone)]
pub struct CameraNoise {
    config: CameraNoiseConfig,
    /// Blur kernel (one side, centre first); `[1.0]` when the blur is off.
    kernel: Vec<f32>,
    /// Scratch: the blurred radiance.
    work: Vec<f32>,
    /// Scratch: the blur's intermediate.
    blur_tmp: Vec<f32>,
}

impl CameraNoise {
    /// Validates `config` and plans the blur.
    pub fn new(config: &CameraNoiseConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config: config.clone(),
            kernel: gaussian_kernel(config.blur_sigma_px),
            work: Vec::new(),
            blur_tmp: Vec::new(),
        })
    }

    /// The config.
    pub fn config(&self) -> &CameraNoiseConfig {
        &self.config
    }

    /// The image's brightness factor, U(1 - j, 1 + j); 1.0 without a draw when the jitter is 0.
    pub fn brightness<R: Rng + ?Sized>(&self, rng: &mut R) -> f32 {
        let j = self.config.brightness_jitter;
        let factor = if j > 0.0 { 1.0 + j * (2.0 * rng.random::<f64>() - 1.0) } else { 1.0 };
        factor as f32
    }

    /// Turns the clean render `out` (with `radiance`, its colour before quantisation, as
    /// [`Renderer::radiance`] gives it) into what the camera records: blurs the radiance, scales
    /// it by `brightness`, adds the colour noise and quantises into `out.rgb`, then adds the depth
    /// noise and the outline holes to `out.depth_mm`. Mask and coverage stay as rendered.
    ///
    /// The random draws, in order: the colour noise (pixel by pixel, channel by channel), then per
    /// pixel the depth noise and the hole draw; a draw whose config value is 0 is skipped. The
    /// same RNG state gives the same image, bit for bit.
    ///
    /// # Panics
    ///
    /// If `radiance` does not hold 3 values per pixel of `out`, or `out`'s buffers do not match
    /// its `width x height` (they always do for a render and its renderer's radiance).
    pub fn apply<R: Rng + ?Sized>(&mut self, radiance: &[f32], brightness: f32, out: &mut Rendered, rng: &mut R) {
        let (w, h) = (out.width as usize, out.height as usize);
        let npx = w * h;
        assert_eq!(radiance.len(), 3 * npx, "radiance: expected 3 values per pixel of the {w} x {h} image");
        assert!(
            out.rgb.len() == 3 * npx && out.depth_mm.len() == npx && out.coverage.len() == npx,
            "render buffers do not match the {w} x {h} image"
        );
        self.work.clear();
        self.work.extend_from_slice(radiance);
        if self.kernel.len() > 1 {
            self.blur_tmp.resize(3 * npx, 0.0);
            blur(&mut self.work, &mut self.blur_tmp, w, h, &self.kernel);
        }
        let sigma = self.config.rgb_noise_sigma as f32;
        let mut normals = NormalPairs::default();
        for (dst, &c) in out.rgb.iter_mut().zip(&self.work) {
            let noise = if sigma > 0.0 { sigma * normals.next(rng) } else { 0.0 };
            *dst = quantize(c * brightness + noise);
        }
        let (dsig, p_hole) = (self.config.depth_noise_mm as f32, self.config.edge_hole_probability as f32);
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
    }
}

/// The simulated camera: a [`Renderer`] for the clean scene and the [`CameraNoise`] on top.
#[derive(Debug, Clone)]
pub struct SimulatedCamera {
    renderer: Renderer,
    noise: CameraNoise,
}

impl SimulatedCamera {
    /// Validates the camera, the bin, the render config and the noise config, and renders the
    /// background.
    pub fn new(
        camera: &CameraModel,
        geometry: &BoxGeometry,
        render: &RenderConfig,
        noise: &CameraNoiseConfig,
    ) -> Result<Self> {
        Ok(Self { renderer: Renderer::new(camera, geometry, render)?, noise: CameraNoise::new(noise)? })
    }

    /// The clean renderer.
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// The noise model.
    pub fn noise(&self) -> &CameraNoise {
        &self.noise
    }

    /// What the camera records of `block` of `size` (x, y, z extents, metres), as a new
    /// [`Rendered`].
    pub fn render<R: Rng + ?Sized>(
        &mut self,
        block: &BlockPose,
        size: [f64; 3],
        rng: &mut R,
    ) -> std::result::Result<Rendered, SceneError> {
        let mut out = Rendered::default();
        self.render_into(block, size, rng, &mut out)?;
        Ok(out)
    }

    /// [`SimulatedCamera::render`] with a ChaCha8 generator seeded from `seed`: the same seed gives
    /// the same image, bit for bit, on every platform.
    pub fn render_seeded(
        &mut self,
        block: &BlockPose,
        size: [f64; 3],
        seed: u64,
    ) -> std::result::Result<Rendered, SceneError> {
        self.render(block, size, &mut ChaCha8Rng::seed_from_u64(seed))
    }

    /// What the camera records of `block` of `size`, into `out` (its buffers reused).
    ///
    /// The random draws, in order: the brightness factor, the three grain phases
    /// ([`GrainPhases::from_unit`]), then those of [`CameraNoise::apply`]; a draw whose config
    /// value is 0 is skipped. The same RNG state gives the same image, bit for bit. An error is
    /// the renderer's (the block out of range or out of view).
    pub fn render_into<R: Rng + ?Sized>(
        &mut self,
        block: &BlockPose,
        size: [f64; 3],
        rng: &mut R,
        out: &mut Rendered,
    ) -> std::result::Result<(), SceneError> {
        let brightness = self.noise.brightness(rng);
        let grain = GrainPhases::from_unit([rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()]);
        self.renderer.render_into(block, size, &grain, out)?;
        self.noise.apply(self.renderer.radiance(), brightness, out, rng);
        Ok(())
    }
}

/// One image of `block` with a fresh [`SimulatedCamera`] (see [`SimulatedCamera::render_seeded`]).
pub fn render_seeded(
    block: &BlockPose,
    size: [f64; 3],
    camera: &CameraModel,
    geometry: &BoxGeometry,
    render: &RenderConfig,
    noise: &CameraNoiseConfig,
    seed: u64,
) -> Result<Rendered> {
    Ok(SimulatedCamera::new(camera, geometry, render, noise)?.render_seeded(block, size, seed)?)
}

/// Standard normal draws by the Box-Muller transform, two per pair of uniforms. Kept by hand (not
/// `rand_distr::Normal`, a ziggurat) so that the images of a seed stay what they were.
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
