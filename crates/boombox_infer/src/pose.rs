//! The pose head: what a pose network's output vector holds ([`PoseLayout`], its entries named in
//! the bundle), how one output becomes a [`PosePrediction`] ([`decode_pose`]: the block, its shape,
//! its resting face, its pose in the box frame and how far to trust it), and the RGB, depth and mask
//! images drawn from that pose ([`render_pose`]) — the paper's outputs, rendered by `boombox_scene`
//! with the box's camera and empty floor.
//!
//! The evaluation (through `boombox_rs`) and the service decode and draw with this code, so a pose
//! is scored exactly as it is served.

use boombox_core::{Background, BlockPose, BoxDescription, Face, Quaternion, Shape, wrap_positive, yaw_period};
use boombox_scene::{GrainPhases, Rendered, Renderer};
use serde::{Deserialize, Serialize};

use crate::error::{InferError, Result};

/// The entries of a pose output, in the order the exporter writes them:
///
/// - `x`, `y`: the block's centre in the box frame, metres;
/// - `var_xy`: the variance of each of `x` and `y` (an isotropic Gaussian), m²;
/// - `cos_2yaw`, `sin_2yaw`: the yaw of a block whose footprint repeats every half turn;
/// - `cos_4yaw`, `sin_4yaw`: the yaw of a square footprint (repeating every quarter turn);
/// - `p_cube`, `p_small_cuboid`, `p_large_cuboid`: the shape's probabilities;
/// - `p_up_x`, `p_up_y`, `p_up_z`: the probabilities that the block's own x, y or z axis points up.
pub const POSE_ENTRIES: [&str; 13] = [
    "x",
    "y",
    "var_xy",
    "cos_2yaw",
    "sin_2yaw",
    "cos_4yaw",
    "sin_4yaw",
    "p_cube",
    "p_small_cuboid",
    "p_large_cuboid",
    "p_up_x",
    "p_up_y",
    "p_up_z",
];

/// Where each entry of [`POSE_ENTRIES`] lies in a pose network's output: the names of the output
/// vector's entries in order, as the bundle stores them. Every entry appears exactly once.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct PoseLayout {
    names: Vec<String>,
}

impl Default for PoseLayout {
    /// [`POSE_ENTRIES`] in their order.
    fn default() -> Self {
        Self::new(POSE_ENTRIES.iter().map(|s| (*s).to_owned()).collect()).unwrap_or_else(|_| unreachable!())
    }
}

impl PoseLayout {
    /// The layout of an output whose entries are `names`, in order; an error unless they are the
    /// entries of [`POSE_ENTRIES`], each once.
    pub fn new(names: Vec<String>) -> Result<Self> {
        let layout = Self { names };
        layout.positions()?;
        Ok(layout)
    }

    fn positions(&self) -> Result<[usize; 13]> {
        let mut index = [usize::MAX; 13];
        for (i, name) in self.names.iter().enumerate() {
            let Some(k) = POSE_ENTRIES.iter().position(|e| e == name) else {
                return Err(InferError::PoseOutput(format!("entry {i} is {name:?}: expected one of {POSE_ENTRIES:?}")));
            };
            if index[k] != usize::MAX {
                return Err(InferError::PoseOutput(format!("{name:?} appears twice (entries {} and {i})", index[k])));
            }
            index[k] = i;
        }
        if let Some(k) = index.iter().position(|&i| i == usize::MAX) {
            return Err(InferError::PoseOutput(format!(
                "{:?} is missing: expected each of {POSE_ENTRIES:?} once, got {:?}",
                POSE_ENTRIES[k], self.names
            )));
        }
        Ok(index)
    }

    /// Checks the layout (after deserialising, which does not).
    pub fn validate(&self) -> Result<()> {
        self.positions().map(|_| ())
    }

    /// The entries' names in output order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Entries of the output vector.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the layout has no entries (never, once validated).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The values of [`POSE_ENTRIES`] (in that order) read from `output`.
    fn read(&self, output: &[f32]) -> Result<[f64; 13]> {
        if output.len() != self.names.len() {
            return Err(InferError::PoseOutput(format!(
                "the network gave {} values, the layout names {}",
                output.len(),
                self.names.len()
            )));
        }
        let index = self.positions()?;
        let mut values = [0.0; 13];
        for (k, &i) in index.iter().enumerate() {
            let v = f64::from(output[i]);
            if !v.is_finite() {
                return Err(InferError::PoseOutput(format!(
                    "{} (entry {i}) is {v}: expected a finite number",
                    POSE_ENTRIES[k]
                )));
            }
            values[k] = v;
        }
        Ok(values)
    }
}

/// What a pose network says about one event, decoded against the box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PosePrediction {
    /// Centre x in the box frame, metres (kept where the block fits on the floor).
    pub x: f64,
    /// Centre y in the box frame, metres.
    pub y: f64,
    /// Yaw of the footprint, radians: in [0, pi/2) for a square footprint, else [0, pi)
    /// ([`BlockPose::yaw`]'s convention).
    pub yaw: f64,
    /// The most probable shape.
    pub shape: Shape,
    /// Its probability.
    pub shape_probability: f64,
    /// The block's own face pointing up (+x: a cuboid standing on its end).
    pub up: Face,
    /// The probability of that resting face (summed over the faces that look alike from above).
    pub up_probability: f64,
    /// Standard deviation of each of x and y, metres.
    pub sigma_m: f64,
    /// The probability, under the predicted Gaussian, that the centre lies within half the
    /// footprint's diagonal of the true one: the paper's localization criterion.
    pub localization_probability: f64,
    /// How far a robot can trust the pick: `localization_probability` times `shape_probability`,
    /// in [0, 1].
    pub confidence: f64,
    /// The block's pose in the box frame (resting on the floor).
    pub block: BlockPose,
    /// Its size (x, y, z extents), from the box's blocks.
    pub size: [f64; 3],
}

impl PosePrediction {
    /// Long and short side of the footprint, metres.
    pub fn footprint(&self) -> [f64; 2] {
        let (a, b) = horizontal_extents(self.size, self.up);
        [a.max(b), a.min(b)]
    }
}

/// The two extents of a block of `size` that lie on the floor when its face `up` points up.
fn horizontal_extents(size: [f64; 3], up: Face) -> (f64, f64) {
    match up.axis() {
        0 => (size[1], size[2]),
        1 => (size[0], size[2]),
        _ => (size[0], size[1]),
    }
}

/// A block of `size` resting on the floor at (x, y) with its own `axis` (0, 1 or 2) pointing up and
/// its footprint at `yaw` ([`BlockPose::yaw`] gives `yaw` back, modulo the footprint's period).
fn resting_pose(x: f64, y: f64, yaw: f64, size: [f64; 3], axis: usize) -> BlockPose {
    match axis {
        0 => BlockPose::standing(x, y, yaw, size),
        1 => {
            // A quarter turn about x (the block's y axis to the box's z), then the yaw about z.
            let tilt = Quaternion::from_axis_angle([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2);
            let turn = Quaternion::from_axis_angle([0.0, 0.0, 1.0], yaw);
            BlockPose { position: [x, y, size[1] / 2.0], rotation: turn * tilt }
        }
        _ => BlockPose::lying(x, y, yaw, size),
    }
}

/// Decodes one pose output (`layout`'s entries) against the box `description`:
///
/// - the shape is the most probable one, its size the box's;
/// - the resting face: the probabilities of the axes whose faces look alike from above (equal
///   vertical extents: any axis of a cube) are summed, and the likeliest group's axis nearest z
///   (z, then y, then x) points up;
/// - the yaw is read from (cos 4yaw, sin 4yaw) when that footprint is square
///   ([`yaw_period`] pi/2), else from (cos 2yaw, sin 2yaw);
/// - the centre is kept where the footprint, turned by the yaw, fits between the walls;
/// - the confidence is the probability that the centre is localized (2-D Gaussian of variance
///   `var_xy` per axis, radius half the footprint's diagonal) times the shape's probability.
pub fn decode_pose(output: &[f32], layout: &PoseLayout, description: &BoxDescription) -> Result<PosePrediction> {
    let v = layout.read(output)?;
    let probabilities = |from: usize| {
        let p = [v[from].max(0.0), v[from + 1].max(0.0), v[from + 2].max(0.0)];
        let total: f64 = p.iter().sum();
        if total > 0.0 { p.map(|q| q / total) } else { [1.0 / 3.0; 3] }
    };
    let p_shape = probabilities(7);
    let best = (0..3).max_by(|&a, &b| p_shape[a].total_cmp(&p_shape[b])).unwrap_or(0);
    let shape = Shape::from_index(best).unwrap_or(Shape::Cube);
    let size = description.blocks.get(shape);
    let p_up = probabilities(10);
    // Group the axes by their vertical extent: the faces of a group look alike from above.
    let same = |a: usize, b: usize| (size[a] - size[b]).abs() <= 1e-6 * size[a].max(size[b]);
    // A group is named by its axis nearest z (a cube, and a cuboid lying flat, report +z).
    const ORDER: [usize; 3] = [2, 1, 0];
    let (axis, up_probability) = ORDER
        .iter()
        .enumerate()
        .filter(|&(i, &k)| ORDER[..i].iter().all(|&j| !same(j, k)))
        .map(|(_, &k)| (k, (0..3).filter(|&j| same(j, k)).map(|j| p_up[j]).sum::<f64>()))
        .fold(None::<(usize, f64)>, |best, c| match best {
            Some(b) if b.1 >= c.1 => Some(b),
            _ => Some(c),
        })
        .unwrap_or((2, 1.0));
    let up = [Face::PlusX, Face::PlusY, Face::PlusZ][axis];
    let period = yaw_period(size, up);
    let yaw = if period < std::f64::consts::PI {
        wrap_positive(v[6].atan2(v[5]) / 4.0, period)
    } else {
        wrap_positive(v[4].atan2(v[3]) / 2.0, period)
    };
    let (a, b) = horizontal_extents(size, up);
    // The turned footprint's half extents along the box's x and y: its centre stays that far from
    // the walls.
    let (c, s) = (yaw.cos().abs(), yaw.sin().abs());
    let (half_x, half_y) = ((a * c + b * s) / 2.0, (a * s + b * c) / 2.0);
    let g = &description.geometry;
    let keep = |value: f64, half_wall: f64, half_block: f64| {
        let limit = (half_wall - half_block).max(0.0);
        value.clamp(-limit, limit)
    };
    let (x, y) = (keep(v[0], g.length / 2.0, half_x), keep(v[1], g.width / 2.0, half_y));
    let sigma_m = v[2].max(0.0).sqrt();
    let radius = a.hypot(b) / 2.0;
    let localization_probability =
        if sigma_m > 0.0 { 1.0 - (-(radius * radius) / (2.0 * sigma_m * sigma_m)).exp() } else { 1.0 };
    let shape_probability = p_shape[best];
    Ok(PosePrediction {
        x,
        y,
        yaw,
        shape,
        shape_probability,
        up,
        up_probability,
        sigma_m,
        localization_probability,
        confidence: localization_probability * shape_probability,
        block: resting_pose(x, y, yaw, size, axis),
        size,
    })
}

/// The RGB, depth and mask images of `pose` drawn by `renderer` (the box's camera and bin), the
/// floor around the block shown as the box's empty floor `background`: where the renderer's own
/// floor differs from it (a real box's camera), each pixel is shifted by the difference in
/// proportion to how much of it is floor.
pub fn render_pose(renderer: &mut Renderer, pose: &PosePrediction, background: &Background) -> Result<Rendered> {
    let mut image = renderer.render(&pose.block, pose.size, &GrainPhases::default())?;
    let floor = boombox_scene::empty_floor(renderer.camera(), renderer.config())?;
    let shift = [0, 1, 2].map(|c| background.rgb[c] - floor.rgb[c]);
    let depth_shift = background.depth_mm - floor.depth_mm;
    if shift.iter().all(|&s| s == 0.0) && depth_shift == 0.0 {
        return Ok(image);
    }
    for (i, &cover) in image.coverage.iter().enumerate() {
        let open = f64::from(1.0 - cover);
        for c in 0..3 {
            let value = f64::from(image.rgb[3 * i + c]) + open * shift[c];
            image.rgb[3 * i + c] = value.round().clamp(0.0, 255.0) as u8;
        }
        if image.mask[i] == 0 && image.depth_mm[i] > 0.0 {
            image.depth_mm[i] += depth_shift as f32;
        }
    }
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;
    use boombox_scene::RenderConfig;

    /// An output in the default layout.
    fn output(x: f32, y: f32, var: f32, yaw2: f32, yaw4: f32, shape: [f32; 3], up: [f32; 3]) -> Vec<f32> {
        let mut v = vec![x, y, var, yaw2.cos(), yaw2.sin(), yaw4.cos(), yaw4.sin()];
        v.extend(shape);
        v.extend(up);
        v
    }

    #[test]
    fn the_layout_names_every_entry_once() {
        let layout = PoseLayout::default();
        assert_eq!(layout.len(), 13);
        let mut names = layout.names().to_vec();
        names.swap(0, 5);
        assert!(PoseLayout::new(names.clone()).is_ok());
        names[3] = "x".into();
        let err = PoseLayout::new(names.clone()).unwrap_err().to_string();
        assert!(err.contains("\"x\" appears twice"), "{err}");
        names.pop();
        names[3] = "cos_2yaw".into();
        let err = PoseLayout::new(names).unwrap_err().to_string();
        assert!(err.contains("\"p_up_z\" is missing"), "{err}");
        let err = PoseLayout::new(vec!["z".into()]).unwrap_err().to_string();
        assert!(err.contains("\"z\""), "{err}");
        let json = serde_json::to_string(&PoseLayout::default()).unwrap();
        let back: PoseLayout = serde_json::from_str(&json).unwrap();
        assert!(back.validate().is_ok() && back.names() == PoseLayout::default().names());
    }

    #[test]
    fn a_cuboid_lying_down_reads_its_half_turn_yaw() {
        let d = BoxDescription::default();
        let out = output(0.05, -0.02, 1e-4, 2.0 * 0.7, 0.0, [0.1, 0.2, 0.7], [0.0, 0.5, 0.5]);
        let p = decode_pose(&out, &PoseLayout::default(), &d).unwrap();
        assert_eq!((p.shape, p.up), (Shape::LargeCuboid, Face::PlusZ));
        assert!((p.up_probability - 1.0).abs() < 1e-12, "y and z up look alike: {}", p.up_probability);
        assert!((p.yaw - 0.7).abs() < 1e-6 && (p.block.yaw() - 0.7).abs() < 1e-6, "{} {}", p.yaw, p.block.yaw());
        assert!((p.x - 0.05).abs() < 1e-7 && (p.y + 0.02).abs() < 1e-7);
        assert!((p.block.position[2] - 0.0125).abs() < 1e-12);
        assert!((p.sigma_m - 0.01).abs() < 1e-6 && (p.shape_probability - 0.7).abs() < 1e-6);
        // sigma 1 cm, radius hypot(10, 2.5) / 2 = 5.15 cm: localized almost surely.
        assert!(p.localization_probability > 0.999 && (p.confidence - 0.7).abs() < 1e-3, "{p:?}");
    }

    #[test]
    fn a_cube_and_a_standing_cuboid_read_the_quarter_turn_yaw() {
        let d = BoxDescription::default();
        let cube = decode_pose(
            &output(0.0, 0.0, 4e-4, 3.0, 4.0 * 0.3, [0.9, 0.05, 0.05], [0.6, 0.2, 0.2]),
            &PoseLayout::default(),
            &d,
        )
        .unwrap();
        assert_eq!(cube.shape, Shape::Cube);
        assert!((cube.up_probability - 1.0).abs() < 1e-9 && (cube.yaw - 0.3).abs() < 1e-6, "{cube:?}");
        // sigma 2 cm against a radius of 1.77 cm: 1 - exp(-0.39)
        let expected = 1.0 - (-(0.025f64.hypot(0.025) / 2.0).powi(2) / (2.0 * 4e-4)).exp();
        assert!((cube.localization_probability - expected).abs() < 1e-6, "{cube:?}");
        let standing = decode_pose(
            &output(0.0, 0.0, 1e-4, 0.0, 4.0 * 0.2, [0.0, 0.1, 0.9], [0.8, 0.1, 0.1]),
            &PoseLayout::default(),
            &d,
        )
        .unwrap();
        assert_eq!((standing.shape, standing.up), (Shape::LargeCuboid, Face::PlusX));
        assert!((standing.yaw - 0.2).abs() < 1e-6 && standing.block.up_face().axis() == 0, "{standing:?}");
        assert!((standing.block.position[2] - 0.05).abs() < 1e-12);
        assert_eq!(standing.footprint(), [0.025, 0.025]);
    }

    #[test]
    fn the_centre_stays_where_the_block_fits_and_bad_outputs_are_refused() {
        let d = BoxDescription::default();
        let p = decode_pose(
            &output(0.5, -0.5, 0.0, 0.0, 0.0, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            &PoseLayout::default(),
            &d,
        )
        .unwrap();
        // A small cuboid along x: its 5 cm side keeps it 2.5 cm from the end walls, its 2.5 cm side
        // 1.25 cm from the side walls.
        assert!((p.x - (0.13 - 0.025)).abs() < 1e-12 && (p.y + (0.0775 - 0.0125)).abs() < 1e-12, "{p:?}");
        // Turned a quarter turn (2 yaw a half turn), the sides swap.
        let turned = decode_pose(
            &output(0.5, -0.5, 0.0, std::f32::consts::PI, 0.0, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            &PoseLayout::default(),
            &d,
        )
        .unwrap();
        assert!((turned.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-6, "{turned:?}");
        assert!((turned.x - (0.13 - 0.0125)).abs() < 1e-6 && (turned.y + (0.0775 - 0.025)).abs() < 1e-6, "{turned:?}");
        assert_eq!((p.sigma_m, p.localization_probability), (0.0, 1.0));
        let mut bad = output(0.0, 0.0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        bad[1] = f32::NAN;
        let err = decode_pose(&bad, &PoseLayout::default(), &d).unwrap_err().to_string();
        assert!(err.contains("y (entry 1) is NaN"), "{err}");
        let err = decode_pose(&bad[..12], &PoseLayout::default(), &d).unwrap_err().to_string();
        assert!(err.contains("12 values") && err.contains("names 13"), "{err}");
    }

    #[test]
    fn rendered_images_show_the_block_on_the_box_floor() {
        let d = BoxDescription::default();
        let p = decode_pose(
            &output(0.03, 0.01, 1e-4, 2.0 * 0.4, 0.0, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            &PoseLayout::default(),
            &d,
        )
        .unwrap();
        let mut renderer = Renderer::new(&d.camera, &d.geometry, &RenderConfig::default()).unwrap();
        let image = render_pose(&mut renderer, &p, &d.background).unwrap();
        let pose = boombox_scene::pose_from_mask(&image.mask, &d.camera, boombox_scene::DEFAULT_UNPROJECT_HEIGHT)
            .unwrap()
            .unwrap();
        assert!((pose.x - 0.03).abs() < 0.002 && (pose.y - 0.01).abs() < 0.002, "{pose:?}");
        assert!((pose.length - 0.05).abs() < 0.004 && (pose.width - 0.025).abs() < 0.004, "{pose:?}");
        // The default box's floor is the render's own: the corner pixel is the background.
        assert_eq!(&image.rgb[..3], &d.background.rgb.map(|c| c as u8));
        // Another floor colour shows around the block, the block itself unchanged.
        let other = Background { rgb: [100.0, 120.0, 140.0], depth_mm: 430.0 };
        let shifted = render_pose(&mut renderer, &p, &other).unwrap();
        assert_eq!(&shifted.rgb[..3], &[100, 120, 140]);
        assert_eq!(shifted.depth_mm[0], 430.0);
        let inside = image.coverage.iter().position(|&c| c == 1.0).unwrap();
        assert_eq!(shifted.rgb[3 * inside..3 * inside + 3], image.rgb[3 * inside..3 * inside + 3]);
        assert_eq!(shifted.depth_mm[inside], image.depth_mm[inside]);
    }
}
