//! The block's own vibration: the first free-free bending and torsion modes of a slender wooden
//! block, which the contact force of every impact carries ([`crate::hertz::ContactPulse`]).
//!
//! A block whose length `L` is at least `min_slenderness` times its larger cross dimension is a
//! free-free beam along its long axis (Timoshenko bending, Saint-Venant torsion):
//!
//! - bending with displacement along a cross axis of thickness `h`: a Timoshenko beam (shear
//!   deformation and rotary inertia, shear coefficient 5/6), whose first free-free frequency and
//!   shape come from its transfer matrix ([`timoshenko_first_mode`]). A pine stick is far from
//!   the Euler-Bernoulli beam: wood's shear modulus is only 4-9 % of its grain modulus, so at
//!   `L / h = 4` shear lowers the first mode by 29-43 % below
//!   `f_EB = 22.373 / (2 pi L^2) * h * sqrt(E_L / (12 rho))` (`(beta_1 L)^2 = 4.730^2`), the limit
//!   it reaches as the beam grows slender. The shape `phi(xi)`, `xi = x / L`, is normalised so
//!   that `int_0^1 (phi^2 + r^2 psi^2) = 1` (`psi` the sections' rotation, `r^2 = I / (A L^2)`:
//!   its modal mass is the block's mass); Euler-Bernoulli's has `phi = 2` at the ends and nodes at
//!   `xi = 0.224` and `0.776`, the stick's has `phi` about 1.6-1.7 at the ends and nodes near 0.236;
//! - torsion of a `b x c` section (`b >= c`): `f_t = 1 / (2 L) * sqrt(G K_t / (rho I_p))` with
//!   `K_t = k b c^3`, `k = 1/3 - 0.21 (c/b) (1 - (c/b)^4 / 12)` (Roark's approximation) and
//!   `I_p = b c (b^2 + c^2) / 12`; rotation shape `sqrt(2) cos(pi xi)`, modal inertia the block's
//!   polar moment `m (b^2 + c^2) / 12`.
//!
//! A mode at or above `nyquist_fraction` of the Nyquist frequency is left out (the recording
//! cannot hold it), and so are all modes of a block shorter than the slenderness bound (a cube:
//! beam theory does not hold; its first elastic modes lie far above the audio band). On the
//! default blocks and box (44.1 kHz) the 10 cm stick keeps its bending (about 6-7 kHz) and
//! torsion (about 4-5 kHz) modes, the 5 cm cuboid its torsion (about 10 kHz) and bending (about
//! 13-20 kHz: shear brings them down from Euler-Bernoulli's 40 kHz; at `L / h = 2` Timoshenko's
//! beam is the coarsest approximation here) modes, the cube none.
//!
//! Each impact carries, per mode, the impulse-weighted value of the mode's shape at its contact
//! points along their normals ([`crate::Impact::mode_shapes`], [`mode_shapes`]): a blow at the
//! stick's end excites bending fully, one at a node or a flat landing (whose contact points
//! cancel) hardly at all.

use std::f64::consts::{PI, SQRT_2};

use serde::{Deserialize, Serialize};

use boombox_core::Config;

use crate::error::{Result, SimError, check_in, check_range, invalid};

/// `beta_1 L` of the Euler-Bernoulli beam's first free-free bending mode.
pub const BETA_1: f64 = 4.730_040_745;
/// Timoshenko's shear coefficient of a rectangular section.
pub const SHEAR_COEFFICIENT: f64 = 5.0 / 6.0;
/// Samples of a mode's shape table along the block, both ends included (256 intervals).
pub const SHAPE_POINTS: usize = 257;

/// Number of mode slots per block: bending along the first and the second cross axis, torsion.
pub const MODE_SLOTS: usize = 3;

/// The wood's elastic and loss ranges behind the block modes, the `[acoustics.block_modes]`
/// table. The defaults are pine at about 12 % moisture; the sources are in each field's doc.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlockModesConfig {
    /// Give the blocks their modes (off: every block is rigid, as the cube is).
    pub enabled: bool,
    /// Young's modulus along the grain, Pa, uniform per box: 8-12 GPa, the span of the pines in
    /// the USDA Wood Handbook (FPL-GTR-190, table 5-3a: eastern white 8.5, red 11.2, loblolly
    /// 12.3 GPa). The Hertz contact's `wood_modulus` is the contact's, not the grain's.
    pub grain_modulus: [f64; 2],
    /// Shear modulus over the grain modulus, uniform per box: 0.04-0.09, the span of the
    /// softwoods' G_LR / E_L and G_LT / E_L in the Wood Handbook (table 5-2).
    pub shear_ratio: [f64; 2],
    /// Loss factor of the wood, uniform per box: 0.005-0.012, the internal friction (tan delta)
    /// of softwoods along the grain at audio frequencies reported by Obataya, Ono and Norimoto
    /// (J. Mater. Sci. 2000, and their review of wood for musical instruments).
    pub loss_factor: [f64; 2],
    /// Least length over the larger cross dimension for a block to be a beam.
    pub min_slenderness: f64,
    /// Modes at or above this fraction of the Nyquist frequency are left out.
    pub nyquist_fraction: f64,
}

impl Default for BlockModesConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            grain_modulus: [8.0e9, 12.0e9],
            shear_ratio: [0.04, 0.09],
            loss_factor: [0.005, 0.012],
            min_slenderness: 2.0,
            nyquist_fraction: 0.95,
        }
    }
}

impl Config for BlockModesConfig {
    type Error = SimError;
    const NAME: &'static str = "BlockModesConfig";

    /// Checks every field; the error names the field and states the expected and actual value.
    fn validate(&self) -> Result<()> {
        check_range("grain_modulus", self.grain_modulus, 1.0e8, 1.0e11)?;
        check_range("shear_ratio", self.shear_ratio, 1.0e-3, 1.0)?;
        check_range("loss_factor", self.loss_factor, 1.0e-5, 1.0)?;
        if !(self.min_slenderness.is_finite() && self.min_slenderness >= 1.0) {
            return Err(invalid(
                "min_slenderness",
                format!("expected a finite value >= 1, got {}", self.min_slenderness),
            ));
        }
        check_in("nyquist_fraction", self.nyquist_fraction, 0.01, 1.0)
    }
}

/// The blocks' wood as one box drew it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wood {
    /// Young's modulus along the grain, Pa.
    pub grain_modulus: f64,
    /// Shear modulus, Pa.
    pub shear_modulus: f64,
    /// Loss factor.
    pub loss_factor: f64,
}

/// What a mode moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeKind {
    /// Bending, the block displaced along its cross axis `axis` (0, 1 or 2 of the block frame).
    Bending {
        /// The block-frame axis of the displacement.
        axis: usize,
    },
    /// Torsion about the long axis.
    Torsion,
}

/// One mode of a block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockMode {
    /// What it moves.
    pub kind: ModeKind,
    /// Which of an impact's [`crate::Impact::mode_shapes`] it reads.
    pub slot: usize,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Loss factor.
    pub loss_factor: f64,
    /// Modal mass, kg (bending), or modal inertia, kg m^2 (torsion).
    pub modal_mass: f64,
    /// The displacement (bending) or rotation (torsion) shape at [`SHAPE_POINTS`] evenly spaced
    /// `xi = x / L` from one end to the other, normalised to the modal mass above.
    pub shape: Vec<f64>,
}

impl BlockMode {
    /// The mode's shape at `xi` in [0, 1] (linear between the table's samples; clamped outside).
    pub fn shape_at(&self, xi: f64) -> f64 {
        let Some(last) = self.shape.len().checked_sub(1) else { return 0.0 };
        let x = xi.clamp(0.0, 1.0) * last as f64;
        let i = (x.floor() as usize).min(last.saturating_sub(1));
        let frac = x - i as f64;
        let next = self.shape.get(i + 1).copied().unwrap_or(self.shape[i]);
        self.shape[i] + frac * (next - self.shape[i])
    }
}

/// The state of a beam section along `xi = x / L`: `(w / L, psi, M L / (E I), V L^2 / (E I))`,
/// displacement, rotation, bending moment and shear force.
type BeamState = [f64; 4];

/// The Timoshenko beam's equations at `Omega^2`: `w' = psi + s2 V`, `psi' = M`,
/// `M' = -V - Omega^2 r2 psi`, `V' = -Omega^2 w` (derivatives along `xi`).
fn beam_derivative(y: &BeamState, omega2: f64, r2: f64, s2: f64) -> BeamState {
    [y[1] + s2 * y[3], y[2], -y[3] - omega2 * r2 * y[1], -omega2 * y[0]]
}

/// One classical Runge-Kutta step of length `h` along the beam.
fn beam_step(y: &BeamState, h: f64, omega2: f64, r2: f64, s2: f64) -> BeamState {
    let along = |a: &BeamState, k: &BeamState, f: f64| -> BeamState { std::array::from_fn(|i| a[i] + f * k[i]) };
    let k1 = beam_derivative(y, omega2, r2, s2);
    let k2 = beam_derivative(&along(y, &k1, h / 2.0), omega2, r2, s2);
    let k3 = beam_derivative(&along(y, &k2, h / 2.0), omega2, r2, s2);
    let k4 = beam_derivative(&along(y, &k3, h), omega2, r2, s2);
    std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// The two free starts at `xi = 0` (unit displacement, unit rotation; no moment, no shear)
/// carried along the beam, each state passed to `visit` with its sample index; returns both at
/// `xi = 1`.
fn carry_free_starts(
    omega: f64,
    r2: f64,
    s2: f64,
    mut visit: impl FnMut(usize, &BeamState, &BeamState),
) -> (BeamState, BeamState) {
    let intervals = SHAPE_POINTS - 1;
    let h = 1.0 / intervals as f64;
    let omega2 = omega * omega;
    let (mut a, mut b) = ([1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]);
    visit(0, &a, &b);
    for i in 1..=intervals {
        a = beam_step(&a, h, omega2, r2, s2);
        b = beam_step(&b, h, omega2, r2, s2);
        visit(i, &a, &b);
    }
    (a, b)
}

/// The determinant of the moment and shear at `xi = 1` over the two free starts: zero at a
/// free-free mode.
fn free_end_determinant(omega: f64, r2: f64, s2: f64) -> f64 {
    let (a, b) = carry_free_starts(omega, r2, s2, |_, _, _| {});
    a[2] * b[3] - b[2] * a[3]
}

/// The first free-free bending mode of a uniform Timoshenko beam from its dimensionless rotary
/// inertia `r2 = I / (A L^2)` and shear flexibility `s2 = E I / (kappa G A L^2)`:
/// `Omega = omega L^2 sqrt(rho A / (E I))` and the displacement shape at [`SHAPE_POINTS`] evenly
/// spaced `xi`, positive at the ends and normalised to `int_0^1 (phi^2 + r2 psi^2) = 1` (`psi`
/// the sections' rotation in the same mode), so its modal mass is the beam's mass. As both
/// parameters go to zero it becomes the Euler-Bernoulli mode, `Omega = BETA_1^2`.
///
/// Free ends carry no moment and no shear: `Omega` is the first root, searched in 10 % steps from
/// a thousandth of `BETA_1^2` upward and bisected, of the determinant of the moment and shear at
/// the far end reached from the two free starts (RK4 over the table's intervals). `None` when
/// no root lies below `BETA_1^2` (shear and rotary inertia only lower it, so only for
/// parameters that are not finite and non-negative).
pub fn timoshenko_first_mode(r2: f64, s2: f64) -> Option<(f64, Vec<f64>)> {
    if !(r2.is_finite() && s2.is_finite() && r2 >= 0.0 && s2 >= 0.0) {
        return None;
    }
    let top = BETA_1 * BETA_1 * 1.001;
    let mut lo = top * 1.0e-3;
    let mut d_lo = free_end_determinant(lo, r2, s2);
    let mut hi = lo;
    loop {
        if hi >= top {
            return None;
        }
        // Successive free-free modes lie much further apart than a 10 % step.
        hi = (hi * 1.1).min(top);
        let d_hi = free_end_determinant(hi, r2, s2);
        if d_hi.signum() != d_lo.signum() {
            break;
        }
        (lo, d_lo) = (hi, d_hi);
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        let d_mid = free_end_determinant(mid, r2, s2);
        if d_mid.signum() == d_lo.signum() {
            (lo, d_lo) = (mid, d_mid);
        } else {
            hi = mid;
        }
    }
    let omega = 0.5 * (lo + hi);
    // Both starts along the beam; the mode is the combination that leaves the far end free (the
    // null vector of their moment-and-shear matrix there).
    let mut starts = Vec::with_capacity(SHAPE_POINTS);
    let (a, b) = carry_free_starts(omega, r2, s2, |_, a, b| starts.push((*a, *b)));
    let c = if a[2].abs() + b[2].abs() >= a[3].abs() + b[3].abs() { [b[2], -a[2]] } else { [b[3], -a[3]] };
    let w: Vec<f64> = starts.iter().map(|(a, b)| c[0] * a[0] + c[1] * b[0]).collect();
    let psi: Vec<f64> = starts.iter().map(|(a, b)| c[0] * a[1] + c[1] * b[1]).collect();
    // Simpson's rule over the even number of intervals.
    let intervals = SHAPE_POINTS - 1;
    let norm: f64 = (0..SHAPE_POINTS)
        .map(|i| {
            let weight = if i == 0 || i == intervals {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            weight * (w[i] * w[i] + r2 * psi[i] * psi[i])
        })
        .sum::<f64>()
        / (3.0 * intervals as f64);
    let scale = w[0].signum() / norm.sqrt();
    if !scale.is_finite() {
        return None;
    }
    Some((omega, w.into_iter().map(|v| v * scale).collect()))
}

/// The block-frame axes of a block of `size`: the long axis, then the two cross axes in order.
fn axes(size: [f64; 3]) -> (usize, [usize; 2]) {
    let long = (0..3).fold(0, |a, i| if size[i] > size[a] { i } else { a });
    let cross = match long {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    };
    (long, cross)
}

/// The modes of a block of `size` (metres, block frame) and `density` (kg/m^3) made of `wood`,
/// below the cut of `config` at `sample_rate` (see the module docs); none when disabled.
pub fn block_modes(
    size: [f64; 3],
    density: f64,
    wood: &Wood,
    sample_rate: f64,
    config: &BlockModesConfig,
) -> Vec<BlockMode> {
    let (long, cross) = axes(size);
    let length = size[long];
    let (s1, s2) = (size[cross[0]], size[cross[1]]);
    if !config.enabled || length < config.min_slenderness * s1.max(s2) {
        return Vec::new();
    }
    let mass = density * length * s1 * s2;
    let mut modes = Vec::with_capacity(MODE_SLOTS);
    for (slot, &axis) in cross.iter().enumerate() {
        let h = size[axis];
        let rotary = h * h / (12.0 * length * length);
        let shear = wood.grain_modulus / (SHEAR_COEFFICIENT * wood.shear_modulus) * rotary;
        let Some((omega, shape)) = timoshenko_first_mode(rotary, shear) else { continue };
        modes.push(BlockMode {
            kind: ModeKind::Bending { axis },
            slot,
            frequency_hz: omega / (2.0 * PI * length * length) * h * (wood.grain_modulus / (12.0 * density)).sqrt(),
            loss_factor: wood.loss_factor,
            modal_mass: mass,
            shape,
        });
    }
    let (b, c) = (s1.max(s2), s1.min(s2));
    let r = c / b;
    let k = 1.0 / 3.0 - 0.21 * r * (1.0 - r.powi(4) / 12.0);
    let torsion_constant = k * b * c.powi(3);
    let polar = b * c * (b * b + c * c) / 12.0;
    let last = (SHAPE_POINTS - 1) as f64;
    modes.push(BlockMode {
        kind: ModeKind::Torsion,
        slot: 2,
        frequency_hz: 1.0 / (2.0 * length) * (wood.shear_modulus * torsion_constant / (density * polar)).sqrt(),
        loss_factor: wood.loss_factor,
        modal_mass: mass * (b * b + c * c) / 12.0,
        shape: (0..SHAPE_POINTS).map(|i| SQRT_2 * (PI * i as f64 / last).cos()).collect(),
    });
    let cut = config.nyquist_fraction * sample_rate / 2.0;
    modes.retain(|m| m.frequency_hz < cut);
    modes
}

/// Per mode slot, the shape of the block's `modes` (of a block of `size`, see [`block_modes`])
/// at a contact at `point` (block frame, metres from its centre) under a force along `normal`
/// (block frame, unit): a bending mode's shape times the normal's component along its
/// displacement, the torsion mode's rotation shape times the lever arm `(point x normal)` along
/// the long axis. Zero in the slots of modes the block does not have (all of a cube's).
pub fn mode_shapes(modes: &[BlockMode], size: [f64; 3], point: [f64; 3], normal: [f64; 3]) -> [f64; MODE_SLOTS] {
    let mut out = [0.0; MODE_SLOTS];
    if modes.is_empty() {
        return out;
    }
    let (long, cross) = axes(size);
    let xi = (point[long] / size[long] + 0.5).clamp(0.0, 1.0);
    let (a, b) = (cross[0], cross[1]);
    // The component along the long axis of point x normal.
    let lever = point[a] * normal[b] - point[b] * normal[a];
    let sign = if (long + 1) % 3 == a { 1.0 } else { -1.0 };
    for m in modes {
        if let Some(slot) = out.get_mut(m.slot) {
            *slot = m.shape_at(xi)
                * match m.kind {
                    ModeKind::Bending { axis } => normal[axis],
                    ModeKind::Torsion => sign * lever,
                };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sigma = (cosh beta - cos beta) / (sinh beta - sin beta)` of the first mode.
    const SIGMA: f64 = 0.982_502_214_576_238;

    /// The Euler-Bernoulli beam's first free-free bending shape at `xi` in [0, 1], normalised to
    /// `int phi^2 = 1`: the slender limit of [`timoshenko_first_mode`].
    fn bending_shape(xi: f64) -> f64 {
        let b = BETA_1 * xi;
        b.cosh() + b.cos() - SIGMA * (b.sinh() + b.sin())
    }

    fn pine() -> Wood {
        Wood { grain_modulus: 10.0e9, shear_modulus: 0.65e9, loss_factor: 0.01 }
    }

    #[test]
    fn bending_shape_is_normalised_with_its_nodes_at_0_224() {
        let sigma = (BETA_1.cosh() - BETA_1.cos()) / (BETA_1.sinh() - BETA_1.sin());
        assert!((SIGMA - sigma).abs() < 1e-15, "{sigma}");
        let n = 20_000;
        let integral: f64 = (0..n).map(|i| bending_shape((i as f64 + 0.5) / n as f64).powi(2)).sum::<f64>() / n as f64;
        assert!((integral - 1.0).abs() < 1e-6, "{integral}");
        assert!((bending_shape(0.0) - 2.0).abs() < 1e-9);
        assert!((bending_shape(1.0) - 2.0).abs() < 1e-6, "{}", bending_shape(1.0));
        assert!(bending_shape(0.2242).abs() < 1e-3 && bending_shape(0.7758).abs() < 1e-3);
        // Orthogonal to the rigid motions: a uniform load and a uniform moment excite nothing.
        let mean: f64 = (0..n).map(|i| bending_shape((i as f64 + 0.5) / n as f64)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 1e-6, "{mean}");
    }

    #[test]
    fn a_slender_timoshenko_beam_is_the_euler_bernoulli_beam() {
        let (omega, shape) = timoshenko_first_mode(1e-9, 1e-9).unwrap();
        assert!((omega / (BETA_1 * BETA_1) - 1.0).abs() < 1e-6, "{omega}");
        let last = (SHAPE_POINTS - 1) as f64;
        for (i, v) in shape.iter().enumerate() {
            assert!(
                (v - bending_shape(i as f64 / last)).abs() < 1e-4,
                "{i}: {v} against {}",
                bending_shape(i as f64 / last)
            );
        }
        assert!(timoshenko_first_mode(-1.0, 0.0).is_none() && timoshenko_first_mode(0.0, f64::NAN).is_none());
        // The config's extreme corner (a cube-long beam whose shear modulus is a thousandth of its
        // grain modulus) still has its mode, far below Euler-Bernoulli's.
        let r2 = 1.0 / 12.0;
        let (omega, shape) = timoshenko_first_mode(r2, r2 / (SHEAR_COEFFICIENT * 1e-3)).unwrap();
        assert!(omega > 0.0 && omega < 0.1 * BETA_1 * BETA_1 && shape[0] > 0.0, "{omega}");
    }

    #[test]
    fn a_short_isotropic_bar_is_lowered_as_astm_e1876s_correction_says() {
        // ASTM E1876's flexural correction factor T1 for a bar of thickness t and length L (here
        // Poisson's ratio 0): f = f_EB / sqrt(T1), T1 = 1 + 6.585 q - 0.868 q^2
        // - 8.340 q^2 / (1 + 6.338 q), q = (t / L)^2. Poisson 0: G = E / 2.
        for slenderness in [4.0, 6.0, 10.0, 20.0] {
            let q = 1.0 / (slenderness * slenderness);
            let t1 = 1.0 + 6.585 * q - 0.868 * q * q - 8.340 * q * q / (1.0 + 6.338 * q);
            let r2 = q / 12.0;
            let (omega, _) = timoshenko_first_mode(r2, 2.0 / SHEAR_COEFFICIENT * r2).unwrap();
            let ratio = omega / (BETA_1 * BETA_1);
            assert!((ratio * t1.sqrt() - 1.0).abs() < 1e-3, "L/t {slenderness}: {ratio} against {}", 1.0 / t1.sqrt());
        }
    }

    #[test]
    fn the_stick_bends_far_below_euler_bernoulli_and_the_cube_has_no_modes() {
        let cfg = BlockModesConfig::default();
        let stick = block_modes([0.10, 0.025, 0.025], 650.0, &pine(), 44_100.0, &cfg);
        let euler_bernoulli = 22.373 / (2.0 * PI * 0.01) * 0.025 * (10.0e9f64 / (12.0 * 650.0)).sqrt();
        assert!((euler_bernoulli - 10_080.0).abs() < 20.0, "{euler_bernoulli}");
        assert_eq!(stick.len(), 3, "{stick:?}");
        // 6611.5 Hz, end shape 1.6753 and nodes at 0.2364 / 0.7636 from the same equations solved
        // independently (scipy's matrix exponential of the transfer matrix, bisection).
        for m in &stick[..2] {
            assert!((m.frequency_hz - 6611.5).abs() < 1.0, "{} Hz", m.frequency_hz);
            assert!((m.shape_at(0.0) - 1.6753).abs() < 1e-3 && (m.shape_at(1.0) - 1.6753).abs() < 1e-3, "{m:?}");
            assert!(m.shape_at(0.2364).abs() < 2e-3 && m.shape_at(0.7636).abs() < 2e-3, "{m:?}");
        }
        // Square section: k = 0.1408, K_t / I_p = 0.845.
        let torsion = 1.0 / 0.2 * (0.65e9 * 0.845 / 650.0f64).sqrt();
        assert!((stick[2].frequency_hz / torsion - 1.0).abs() < 1e-3, "{:?} against {torsion}", stick[2]);
        assert!((stick[2].shape_at(0.0) - SQRT_2).abs() < 1e-12 && stick[2].shape_at(0.5).abs() < 1e-12);
        // The short cuboid: bending at 16.4 kHz (Euler-Bernoulli: 40 kHz), under the cut.
        let short = block_modes([0.05, 0.025, 0.025], 650.0, &pine(), 44_100.0, &cfg);
        assert_eq!(short.len(), 3, "{short:?}");
        assert!((short[0].frequency_hz - 16_395.0).abs() < 5.0, "{:?}", short[0]);
        let low_rate = block_modes([0.05, 0.025, 0.025], 650.0, &pine(), 32_000.0, &cfg);
        assert_eq!(low_rate.iter().map(|m| m.kind).collect::<Vec<_>>(), vec![ModeKind::Torsion], "{low_rate:?}");
        assert!(block_modes([0.025; 3], 650.0, &pine(), 44_100.0, &cfg).is_empty());
        assert!(
            block_modes([0.10, 0.025, 0.025], 650.0, &pine(), 44_100.0, &BlockModesConfig { enabled: false, ..cfg })
                .is_empty()
        );
    }

    #[test]
    fn a_blow_on_the_end_bends_and_one_on_the_node_does_not() {
        let size = [0.10, 0.025, 0.025];
        let modes = block_modes(size, 650.0, &pine(), 44_100.0, &BlockModesConfig::default());
        let end_shape = modes[1].shape_at(1.0);
        let down = [0.0, 0.0, 1.0];
        let end = mode_shapes(&modes, size, [0.05, 0.0, -0.0125], down);
        assert!((end[1] - end_shape).abs() < 1e-12 && end[0].abs() < 1e-12, "{end:?}");
        let node = mode_shapes(&modes, size, [0.05 - 0.0236, 0.0, -0.0125], down);
        assert!(node[1].abs() < 0.01, "{node:?}");
        // At the end, off the axis by 12.5 mm: the lever arm 12.5 mm times sqrt(2).
        let edge = mode_shapes(&modes, size, [0.05, 0.0125, -0.0125], down);
        assert!((edge[2].abs() - 0.0125 * SQRT_2).abs() < 1e-9, "{edge:?}");
        assert_eq!(mode_shapes(&[], [0.025; 3], [0.0125; 3], down), [0.0; 3]);
    }
}
