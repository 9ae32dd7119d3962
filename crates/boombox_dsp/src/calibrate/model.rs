//! The propagation model the calibration fits: the paths of a floor tap's bending wave to each
//! mic on the unfolded bin (the simulator's image model, `boombox_sim::plate_images`, restated
//! here: the direct path, images in the floor's edges and the echo off the free rim above the
//! mic) and their sum, the transfer function from the tap to the mic.
//!
//! Conventions as in the simulator's `plate` module: edge coefficients in the physics convention
//! (`e^(i (k r - w t))`), corner transmission `t = 0.5 cos (cos + i sqrt(1 + sin^2))` at
//! incidence `cos`, reflection `r = t - 1`, the rim's `-i`. The transfer function is returned in
//! the DFT convention of `realfft` (signals `e^(+i w t)`: every physics coefficient conjugated).

use boombox_core::{BoxGeometry, Mic, Wall};
use realfft::num_complex::Complex64;

/// One path from a floor point to a mic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Path {
    /// Unfolded length, m.
    pub distance: f64,
    /// Product of the edge coefficients (physics convention).
    pub coefficient: Complex64,
    /// Share of the length on the floor (the rest runs up the mic's wall).
    pub floor_share: f64,
}

/// Corner transmission at incidence `cos` (physics convention).
fn transmission(cos: f64) -> Complex64 {
    let c = cos.clamp(0.0, 1.0);
    Complex64::new(0.5 * c * c, 0.5 * c * (2.0 - c * c).sqrt())
}

/// The axis (0 = x, 1 = y) of `wall`'s normal and the lattice cell beyond it.
fn exit(wall: Wall) -> (usize, [i64; 2]) {
    match wall {
        Wall::MinusX => (0, [-1, 0]),
        Wall::PlusX => (0, [1, 0]),
        Wall::PlusY => (1, [0, 1]),
        Wall::MinusY => (1, [0, -1]),
    }
}

/// The image of floor point `p` in lattice cell `(i, j)` of the mirrored floor rectangles.
fn image(i: i64, j: i64, p: [f64; 2], l: f64, w: f64) -> [f64; 2] {
    let sx = if i.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    let sy = if j.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    [i as f64 * l + sx * p[0], j as f64 * w + sy * p[1]]
}

/// Most lattice-line crossings a path of the orders used here can have.
const MAX_CROSSINGS: usize = 64;

/// The path from image `(i, j)` of floor point `source` to `q` beyond `wall`'s floor edge, if it
/// is a path of the image model: it crosses floor edges inside the floor (each a reflection),
/// then leaves through the mic's edge (a transmission) and stays in the mic's wall.
fn lattice_path(source: [f64; 2], i: i64, j: i64, q: [f64; 2], wall: Wall, l: f64, w: f64) -> Option<Path> {
    let p = image(i, j, source, l, w);
    let d = [q[0] - p[0], q[1] - p[1]];
    let len = d[0].hypot(d[1]);
    if len <= 0.0 {
        return None;
    }
    let cell = |x: f64, size: f64| (x / size + 0.5).floor() as i64;
    let mut crossings = [(0.0f64, 0usize, 0i64); MAX_CROSSINGS];
    let mut count = 0;
    for (axis, size) in [(0usize, l), (1usize, w)] {
        let (cp, cq) = (cell(p[axis], size), cell(q[axis], size));
        let dir = if cq > cp { 1 } else { -1 };
        for n in cp.min(cq)..cp.max(cq) {
            if count == MAX_CROSSINGS {
                return None;
            }
            crossings[count] = (((n as f64 + 0.5) * size - p[axis]) / d[axis], axis, dir);
            count += 1;
        }
    }
    let crossings = &mut crossings[..count];
    crossings.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let (exit_axis, exit_cell) = exit(wall);
    let mut cur = [cell(p[0], l), cell(p[1], w)];
    if cur != [i, j] {
        return None;
    }
    let mut coefficient = Complex64::new(1.0, 0.0);
    let mut floor_share = None;
    for &(s, axis, dir) in crossings.iter() {
        let mut next = cur;
        next[axis] += dir;
        let cos = d[axis].abs() / len;
        match floor_share {
            None if cur == [0, 0] && next == exit_cell => {
                coefficient *= transmission(cos);
                floor_share = Some(s);
            }
            None => coefficient *= transmission(cos) - 1.0,
            Some(_) if axis != exit_axis => return None,
            Some(_) => {}
        }
        cur = next;
    }
    floor_share.map(|floor_share| Path { distance: len, coefficient, floor_share })
}

/// Every path of the image model from floor point `source` to `mic` with at most `order`
/// reflections at floor edges, each with its echo off the free rim above the mic when `rim`
/// (`r = -i`, `2 (H - height)` longer), into `out` (cleared first).
pub fn floor_paths(geometry: &BoxGeometry, source: [f64; 2], mic: &Mic, order: u32, rim: bool, out: &mut Vec<Path>) {
    out.clear();
    let (l, w) = (geometry.length, geometry.width);
    let q = mic.unfolded(geometry);
    let n = mic.wall.outward();
    let extra = 2.0 * (geometry.height - mic.height).max(0.0);
    let q_rim = [q[0] + n[0] * extra, q[1] + n[1] * extra];
    let order = i64::from(order);
    for i in -order..=order {
        let rest = order - i.abs();
        for j in -rest..=rest {
            if let Some(p) = lattice_path(source, i, j, q, mic.wall, l, w) {
                out.push(p);
            }
            if rim && let Some(mut p) = lattice_path(source, i, j, q_rim, mic.wall, l, w) {
                p.coefficient *= Complex64::new(0.0, -1.0);
                out.push(p);
            }
        }
    }
}

/// The transfer function (velocity per force, up to the plate's admittance) of `paths` at the
/// angular frequencies whose square roots are `sqrt_omega`, into `out`, DFT convention: per path
/// `conj(c) E(k r) e^(-i k r) e^(-k r eta / 4)`, `k = sqrt(w) / a`, with the Kirchhoff plate's
/// envelope `E(x) = sqrt(2 / (pi x)) e^(+i pi/4) (1 + i / (8 x) - 9 / (128 x^2))` (the far field
/// and Hankel's next terms, conjugated) and the path's loss factor
/// `eta = floor_share eta_floor + (1 - floor_share) eta_wall`.
pub fn transfer(
    paths: &[Path],
    sqrt_omega: &[f64],
    plate_constant: f64,
    eta_floor: f64,
    eta_wall: f64,
    out: &mut [Complex64],
) {
    out.iter_mut().for_each(|v| *v = Complex64::new(0.0, 0.0));
    let quarter = Complex64::from_polar(1.0, std::f64::consts::FRAC_PI_4);
    for p in paths {
        let eta = p.floor_share * eta_floor + (1.0 - p.floor_share) * eta_wall;
        let c = p.coefficient.conj() * quarter;
        for (o, &s) in out.iter_mut().zip(sqrt_omega) {
            let x = s / plate_constant * p.distance;
            if x <= 0.0 {
                continue;
            }
            let u = 1.0 / x;
            let series = Complex64::new(1.0 - 9.0 / 128.0 * u * u, u / 8.0);
            let amplitude = (2.0 / std::f64::consts::PI * u).sqrt() * (-x * eta / 4.0).exp();
            *o += c * series * Complex64::from_polar(amplitude, -x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_direct_path_passes_the_mic_corner_and_images_reflect() {
        let g = BoxGeometry::default();
        let mic = Mic { wall: Wall::MinusX, along: 0.0, height: 0.04 };
        let mut paths = Vec::new();
        floor_paths(&g, [0.0, 0.0], &mic, 0, false, &mut paths);
        assert_eq!(paths.len(), 1);
        let p = paths[0];
        assert!((p.distance - 0.17).abs() < 1e-12 && (p.floor_share - 0.13 / 0.17).abs() < 1e-12, "{p:?}");
        assert!((p.coefficient - Complex64::new(0.5, 0.5)).norm() < 1e-12, "normal incidence: {p:?}");
        floor_paths(&g, [0.0, 0.0], &mic, 1, true, &mut paths);
        // Direct, the images in the two long edges and in the far edge; the direct path and the
        // far image with their rim echoes (-i); the side images' echoes would pass a wall-wall
        // corner (the simulator drops those paths too).
        assert_eq!(paths.len(), 6, "{paths:?}");
        let rim = paths.iter().find(|p| (p.distance - 0.17 - 0.18).abs() < 1e-9).expect("rim echo");
        assert!((rim.coefficient - Complex64::new(0.5, -0.5)).norm() < 1e-12, "{rim:?}");
        // The side image: a reflection off the long edge (|r| 0.88 at its incidence) and the
        // transmission into the mic's wall (|t| 0.52).
        let side = paths.iter().find(|p| (p.distance - 0.17f64.hypot(0.155)).abs() < 1e-9).expect("side image");
        assert!((side.coefficient.norm() - 0.459).abs() < 0.002, "{side:?}");
        let mut h = vec![Complex64::new(0.0, 0.0); 3];
        let direct: Vec<Path> = paths.iter().copied().filter(|p| (p.distance - 0.17).abs() < 1e-12).collect();
        transfer(&direct, &[10.0, 100.0, 200.0], 0.9, 0.0, 0.0, &mut h);
        // The far field: |E| = sqrt(2 / (pi k r)) times |t|.
        let k = 100.0 / 0.9;
        let want = (2.0 / (std::f64::consts::PI * k * 0.17)).sqrt() * 0.5f64.sqrt();
        assert!((h[1].norm() / want - 1.0).abs() < 0.01, "{} {want}", h[1].norm());
    }
}
