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
//!
//! The render is clean: no random numbers are drawn here. The wood grain's placement on the block
//! is an input ([`GrainPhases`]); the camera's imperfections (brightness jitter, sensor noise,
//! blur, depth holes) are the simulator's, applied to a clean render and its
//! [`Renderer::radiance`] (`boombox_sim::camera_noise`).
//!
//! The parts, one job each: [`config`] (what the scene looks like), `bin` (the bin's shading and
//! the camera rays), `cast` (ray casting against the block), `hull` (its silhouette) and
//! [`grain`] (the wood grain).

use boombox_core::{BlockPose, BoxGeometry, CameraModel};

use crate::error::{Result, SceneError, out_of_range};

mod bin;
mod cast;
pub mod config;
pub mod grain;
mod hull;

use bin::{Bin, floor_depth_mm, floor_rgb, unit_light};
use cast::{BoxCaster, check_visible};
pub use config::RenderConfig;
pub use grain::GrainPhases;
use grain::{Grain, GrainTables};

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

/// The sRGB byte of a linear 0-255 colour value: rounded half up, clamped to 0-255.
pub fn quantize(c: f32) -> u8 {
    // Round half up; the float-to-int `as` truncates, and saturates (NaN cannot occur here).
    (c.clamp(0.0, 255.0) + 0.5) as u8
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
    /// The last render's colour in linear 0-255 floats, before quantisation.
    radiance: Vec<f32>,
    grain_tables: GrainTables,
}

impl Renderer {
    /// Validates the camera, geometry and config, and renders the background.
    pub fn new(camera: &CameraModel, geometry: &BoxGeometry, config: &RenderConfig) -> Result<Self> {
        camera.validate()?;
        geometry.validate()?;
        config.validate()?;
        let bin = Bin::new(camera, geometry, config);
        let (bg_rgb, bg_depth) = bin.background(config.supersampling);
        Ok(Self {
            config: config.clone(),
            light: unit_light(config),
            radiance: bg_rgb.clone(),
            bin,
            bg_rgb,
            bg_depth,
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

    /// The empty bin.
    pub fn background(&self) -> Background {
        Background {
            width: self.bin.camera.width,
            height: self.bin.camera.height_px,
            rgb: self.bg_rgb.iter().map(|&c| quantize(c)).collect(),
            depth_mm: self.bg_depth.clone(),
        }
    }

    /// The colour of the last successful render before quantisation: linear 0-255 floats,
    /// `height x width x 3`, row-major like [`Rendered::rgb`], which is [`quantize`] of it (what
    /// a camera model blurs and adds noise to). The background before the first render.
    pub fn radiance(&self) -> &[f32] {
        &self.radiance
    }

    /// Renders `block` of `size` (x, y, z extents, metres) with its grain at `grain` into a new
    /// [`Rendered`].
    pub fn render(&mut self, block: &BlockPose, size: [f64; 3], grain: &GrainPhases) -> Result<Rendered> {
        let mut out = Rendered::default();
        self.render_into(block, size, grain, &mut out)?;
        Ok(out)
    }

    /// Renders `block` of `size` with its grain at `grain` into `out`, reusing its buffers
    /// (resized to the camera's image). The same inputs give the same image, bit for bit.
    pub fn render_into(
        &mut self,
        block: &BlockPose,
        size: [f64; 3],
        grain: &GrainPhases,
        out: &mut Rendered,
    ) -> Result<()> {
        block.validate()?;
        for (field, v) in [("size.x", size[0]), ("size.y", size[1]), ("size.z", size[2])] {
            if !(v.is_finite() && v > 0.0) {
                return Err(out_of_range(field, v, "a finite block extent > 0 m"));
            }
        }
        let cam = self.bin.camera;
        let cfg = &self.config;
        let caster = BoxCaster::new(block, size, &cam, self.light, cfg.wood_albedo);
        check_visible(&cam, block, size, &caster)?;
        let grain = Grain::new(cfg, &self.grain_tables, grain);

        let (w, h) = (cam.width as usize, cam.height_px as usize);
        let npx = w * h;
        out.width = cam.width;
        out.height = cam.height_px;
        out.depth_mm.clear();
        out.depth_mm.extend_from_slice(&self.bg_depth);
        out.mask.clear();
        out.mask.resize(npx, 0);
        out.coverage.clear();
        out.coverage.resize(npx, 0.0);
        self.radiance.copy_from_slice(&self.bg_rgb);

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
                                Some((t, face, p)) if t < cam.height => {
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
                        self.radiance[3 * i + k] = (acc[k] / n_rays) as f32;
                    }
                    out.depth_mm[i] = (depth / n_rays * 1000.0) as f32;
                    let cov = hits as f64 / n_rays;
                    out.coverage[i] = cov as f32;
                    out.mask[i] = u8::from(cov >= 0.5);
                }
            }
        }

        if !seen {
            return Err(SceneError::OutOfView { position: block.position, size, rays_per_px: cfg.rays_per_px() });
        }
        out.rgb.clear();
        out.rgb.extend(self.radiance.iter().map(|&c| quantize(c)));
        Ok(())
    }
}

/// Renders one scene with a fresh [`Renderer`] (use a `Renderer` to render many).
pub fn render(
    block: &BlockPose,
    size: [f64; 3],
    camera: &CameraModel,
    geometry: &BoxGeometry,
    config: &RenderConfig,
    grain: &GrainPhases,
) -> Result<Rendered> {
    Renderer::new(camera, geometry, config)?.render(block, size, grain)
}

/// The empty bin's colour and depth (see [`Renderer::background`]).
pub fn background(camera: &CameraModel, geometry: &BoxGeometry, config: &RenderConfig) -> Result<Background> {
    Ok(Renderer::new(camera, geometry, config)?.background())
}

/// The empty floor as `camera` sees it rendered with `config`: the colour of a pixel wholly on the
/// floor (its bytes in the rendered image, 0..=255) and its depth, mm. It does not depend on the
/// bin's size: the floor is flat and evenly lit. A box description's
/// [`boombox_core::Background`] must be this for the images rendered of its box with `config`.
pub fn empty_floor(camera: &CameraModel, config: &RenderConfig) -> Result<boombox_core::Background> {
    camera.validate()?;
    config.validate()?;
    Ok(boombox_core::Background {
        rgb: floor_rgb(config).map(|c| f64::from(quantize(c))),
        depth_mm: f64::from(floor_depth_mm(camera)),
    })
}
