//! Propagation paths on the unfolded bin: image sources on the floor rectangle, corner
//! transmission into the walls, the free top rim.
//!
//! The four walls are unfolded flat around the floor; a sensor sits its height beyond its floor
//! edge. The floor's images live on the lattice of mirrored rectangles (cell `(i, j)` holds the
//! image with `|i|` reflections at x edges and `|j|` at y edges). A path is the straight line
//! from an image to the receiver; walking its crossings with the lattice lines in order says
//! what happens at each: entering the floor from the source's wall (transmission `t`), a
//! reflection at a floor edge (`r`), leaving the floor through the receiver's edge (`t`). A path
//! that would touch a vertical wall-wall corner is dropped. A wall impact reaches its own sensor
//! directly in the wall (plus its echoes off the floor corner and the free rim), and the others
//! across two corners.

use boombox_core::{BoxGeometry, Surface, Wall};
use realfft::num_complex::Complex64;

use crate::plate::{RIM_REFLECTION, corner_reflection, corner_transmission};

/// Axis of a wall's normal (0 = x, 1 = y) and the integer cell offset across it.
fn wall_axis_offset(wall: Wall) -> (usize, [i64; 2]) {
    match wall {
        Wall::MinusX => (0, [-1, 0]),
        Wall::PlusX => (0, [1, 0]),
        Wall::PlusY => (1, [0, 1]),
        Wall::MinusY => (1, [0, -1]),
    }
}

/// Where a wave starts, in the unfolded floor plane (box frame, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SourcePoint {
    /// A point of the floor.
    Floor([f64; 2]),
    /// A point of a wall, unfolded: its height beyond the wall's floor edge.
    Wall {
        /// The wall struck.
        wall: Wall,
        /// Unfolded position.
        unfolded: [f64; 2],
    },
}

impl SourcePoint {
    /// The unfolded source of an impact at box-frame `point` on `surface`, clamped onto that
    /// surface.
    pub fn from_impact(geometry: &BoxGeometry, surface: Surface, point: [f64; 3]) -> Self {
        const EPS: f64 = 1e-7;
        let (hl, hw) = (geometry.length / 2.0 - EPS, geometry.width / 2.0 - EPS);
        let x = point[0].clamp(-hl, hl);
        let y = point[1].clamp(-hw, hw);
        let z = point[2].clamp(EPS, geometry.height);
        let (l2, w2) = (geometry.length / 2.0, geometry.width / 2.0);
        match surface {
            Surface::Floor => SourcePoint::Floor([x, y]),
            Surface::Wall(wall) => {
                let unfolded = match wall {
                    Wall::MinusX => [-l2 - z, y],
                    Wall::PlusX => [l2 + z, y],
                    Wall::PlusY => [x, w2 + z],
                    Wall::MinusY => [x, -w2 - z],
                };
                SourcePoint::Wall { wall, unfolded }
            }
        }
    }

    fn position(&self) -> [f64; 2] {
        match *self {
            SourcePoint::Floor(p) => p,
            SourcePoint::Wall { unfolded, .. } => unfolded,
        }
    }
}

/// A sensor as the waves see it: its wall, unfolded position and height on the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Receiver {
    /// The wall the sensor is glued to.
    pub wall: Wall,
    /// Unfolded floor-plane position.
    pub position: [f64; 2],
    /// Height above the floor, m.
    pub height: f64,
}

/// Loss factors of the plates of one session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Losses {
    /// Floor loss factor.
    pub floor: f64,
    /// Wall loss factors in channel order of the walls.
    pub walls: [f64; 4],
}

/// One propagation path from a source to a receiver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatePath {
    /// Unfolded path length, m.
    pub distance: f64,
    /// Length-weighted loss factor along the path (floor and wall parts).
    pub eta: f64,
    /// Product of the edge coefficients along the path (physics convention).
    pub coefficient: Complex64,
    /// Number of reflections at floor edges (the image order).
    pub reflections: u32,
}

/// Enumerates the paths of the image model on a bin.
#[derive(Debug, Clone)]
pub struct ImageTracer {
    length: f64,
    width: f64,
    height: f64,
    order: u32,
    rim: bool,
}

#[derive(Debug, Clone, Copy, Default)]
struct Crossing {
    s: f64,
    axis: usize,
    dir: i64,
}

const MAX_CROSSINGS: usize = 96;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    BeforeEntry,
    Floor,
    AfterExit,
}

fn image_of(i: i64, j: i64, p: [f64; 2], l: f64, w: f64) -> [f64; 2] {
    let sx = if i.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    let sy = if j.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    [i as f64 * l + sx * p[0], j as f64 * w + sy * p[1]]
}

impl ImageTracer {
    /// A tracer for `geometry` keeping images up to `order` reflections, with or without the
    /// first echo of each path off the free top rim above the receiver.
    pub fn new(geometry: &BoxGeometry, order: u32, rim: bool) -> Self {
        Self { length: geometry.length, width: geometry.width, height: geometry.height, order, rim }
    }

    /// Writes every path from `source` to `receiver` into `out` (cleared first) and returns the
    /// coverage radius: the length of the shortest valid path of order `order + 1`. Every
    /// lattice path up to that length is kept, none beyond it (so the late tail takes over from
    /// there); `f64::INFINITY` when there is no such path.
    pub fn trace(&self, source: SourcePoint, receiver: &Receiver, losses: &Losses, out: &mut Vec<PlatePath>) -> f64 {
        out.clear();
        let order = i64::from(self.order);
        let mic_eta = losses.walls[receiver.wall.channel()];
        let outward = receiver.wall.outward();
        let rim_extra = 2.0 * (self.height - receiver.height).max(0.0);
        let rim_pos = [receiver.position[0] + outward[0] * rim_extra, receiver.position[1] + outward[1] * rim_extra];

        // Shortest valid path of the first order not kept.
        let mut coverage = f64::INFINITY;
        let next = order + 1;
        for i in -next..=next {
            let rest = next - i.abs();
            for j in [-rest, rest] {
                if let Some(p) = self.lattice_path(source, i, j, receiver.position, receiver.wall, losses, mic_eta) {
                    coverage = coverage.min(p.distance);
                }
                if rest == 0 {
                    break;
                }
            }
        }

        if let SourcePoint::Wall { wall, unfolded } = source
            && wall == receiver.wall
        {
            self.own_wall_paths(wall, unfolded, receiver, rim_pos, mic_eta, out);
        }
        for i in -order..=order {
            let rest = order - i.abs();
            for j in -rest..=rest {
                for (pos, extra) in [(receiver.position, None), (rim_pos, Some(RIM_REFLECTION))] {
                    if extra.is_some() && !self.rim {
                        continue;
                    }
                    if let Some(mut p) = self.lattice_path(source, i, j, pos, receiver.wall, losses, mic_eta)
                        && p.distance <= coverage
                    {
                        if let Some(c) = extra {
                            p.coefficient *= c;
                        }
                        out.push(p);
                    }
                }
            }
        }
        coverage
    }

    /// Paths that stay in the struck wall: direct, off the floor corner, off the rim.
    fn own_wall_paths(
        &self,
        wall: Wall,
        s: [f64; 2],
        receiver: &Receiver,
        rim_pos: [f64; 2],
        eta: f64,
        out: &mut Vec<PlatePath>,
    ) {
        let m = receiver.position;
        let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        out.push(PlatePath { distance: dist(s, m), eta, coefficient: Complex64::new(1.0, 0.0), reflections: 0 });
        if self.rim {
            out.push(PlatePath { distance: dist(s, rim_pos), eta, coefficient: RIM_REFLECTION, reflections: 0 });
        }
        let (axis, _) = wall_axis_offset(wall);
        let edge = match wall {
            Wall::MinusX => -self.length / 2.0,
            Wall::PlusX => self.length / 2.0,
            Wall::PlusY => self.width / 2.0,
            Wall::MinusY => -self.width / 2.0,
        };
        let mut mirrored = s;
        mirrored[axis] = 2.0 * edge - s[axis];
        let d = dist(mirrored, m);
        if d > 0.0 {
            let cos = (m[axis] - mirrored[axis]).abs() / d;
            out.push(PlatePath { distance: d, eta, coefficient: corner_reflection(cos), reflections: 0 });
        }
    }

    /// The path from lattice image `(i, j)` of `source` to the receiver point `q` beyond the
    /// floor edge of `mic_wall`, if it is a valid path of the image model.
    #[allow(clippy::too_many_arguments)]
    fn lattice_path(
        &self,
        source: SourcePoint,
        i: i64,
        j: i64,
        q: [f64; 2],
        mic_wall: Wall,
        losses: &Losses,
        mic_eta: f64,
    ) -> Option<PlatePath> {
        let (l, w) = (self.length, self.width);
        let p = image_of(i, j, source.position(), l, w);
        let d = [q[0] - p[0], q[1] - p[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if len <= 0.0 {
            return None;
        }
        let cell = |x: f64, size: f64| (x / size + 0.5).floor() as i64;
        let mut crossings = [Crossing::default(); MAX_CROSSINGS];
        let mut count = 0usize;
        for (axis, size) in [(0usize, l), (1usize, w)] {
            let (cp, cq) = (cell(p[axis], size), cell(q[axis], size));
            if cp == cq {
                continue;
            }
            let dir = if cq > cp { 1 } else { -1 };
            for n in cp.min(cq)..cp.max(cq) {
                if count == MAX_CROSSINGS {
                    return None;
                }
                let line = (n as f64 + 0.5) * size;
                crossings[count] = Crossing { s: (line - p[axis]) / d[axis], axis, dir };
                count += 1;
            }
        }
        let crossings = &mut crossings[..count];
        crossings.sort_unstable_by(|a, b| a.s.total_cmp(&b.s));

        let (exit_axis, exit_off) = wall_axis_offset(mic_wall);
        let exit_cell = exit_off;
        let mut cur = [cell(p[0], l), cell(p[1], w)];
        let (mut phase, src_eta, entry_axis) = match source {
            SourcePoint::Floor(_) => {
                if cur != [i, j] {
                    return None;
                }
                (Phase::Floor, losses.floor, usize::MAX)
            }
            SourcePoint::Wall { wall, .. } => {
                (Phase::BeforeEntry, losses.walls[wall.channel()], wall_axis_offset(wall).0)
            }
        };
        let mut coef = Complex64::new(1.0, 0.0);
        let (mut s_entry, mut s_exit) = (0.0, 1.0);
        let mut reflections = 0u32;
        for c in crossings.iter() {
            let mut new = cur;
            new[c.axis] += c.dir;
            let cos = d[c.axis].abs() / len;
            match phase {
                Phase::BeforeEntry => {
                    if new == [i, j] && c.axis == entry_axis {
                        coef *= corner_transmission(cos);
                        s_entry = c.s;
                        phase = Phase::Floor;
                    } else if c.axis != entry_axis {
                        return None;
                    }
                }
                Phase::Floor => {
                    if cur == [0, 0] && new == exit_cell {
                        coef *= corner_transmission(cos);
                        s_exit = c.s;
                        phase = Phase::AfterExit;
                    } else {
                        coef *= corner_reflection(cos);
                        reflections += 1;
                    }
                }
                Phase::AfterExit => {
                    if c.axis != exit_axis {
                        return None;
                    }
                }
            }
            cur = new;
        }
        if phase != Phase::AfterExit {
            return None;
        }
        let eta = src_eta * s_entry + losses.floor * (s_exit - s_entry) + mic_eta * (1.0 - s_exit);
        Some(PlatePath { distance: len, eta, coefficient: coef, reflections })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (BoxGeometry, Losses) {
        (BoxGeometry::default(), Losses { floor: 0.1, walls: [0.05; 4] })
    }

    fn receiver(g: &BoxGeometry, wall: Wall) -> Receiver {
        let m = boombox_core::Mic { wall, along: 0.0, height: 0.04 };
        Receiver { wall, position: m.unfolded(g), height: 0.04 }
    }

    #[test]
    fn direct_floor_path_is_one_transmission() {
        let (g, losses) = setup();
        let tracer = ImageTracer::new(&g, 0, false);
        let mut out = Vec::new();
        let rx = receiver(&g, Wall::MinusX);
        let cov = tracer.trace(SourcePoint::Floor([0.05, 0.0]), &rx, &losses, &mut out);
        assert_eq!(out.len(), 1);
        let p = out[0];
        assert!((p.distance - (0.05 + 0.13 + 0.04)).abs() < 1e-12);
        assert!((p.coefficient - corner_transmission(1.0)).norm() < 1e-12);
        // 0.18 m on the floor, 0.04 m on the wall.
        assert!((p.eta - (0.1 * 0.18 + 0.05 * 0.04) / 0.22).abs() < 1e-12);
        assert!(cov.is_finite() && cov > p.distance);
    }

    #[test]
    fn first_order_images_match_mirror_geometry() {
        let (g, losses) = setup();
        let tracer = ImageTracer::new(&g, 1, false);
        let mut out = Vec::new();
        let rx = receiver(&g, Wall::MinusX);
        let src = [0.10, 0.02];
        tracer.trace(SourcePoint::Floor(src), &rx, &losses, &mut out);
        // Direct, off +x edge, off +y edge, off -y edge; the -x edge image would have to cross the
        // receiver's own edge first.
        assert_eq!(out.len(), 4, "{out:?}");
        let m = rx.position;
        let img_px = [g.length - src[0], src[1]];
        let d = ((img_px[0] - m[0]).powi(2) + (img_px[1] - m[1]).powi(2)).sqrt();
        assert!(out.iter().any(|p| (p.distance - d).abs() < 1e-12 && p.reflections == 1));
        let img_py = [src[0], g.width - src[1]];
        let d = ((img_py[0] - m[0]).powi(2) + (img_py[1] - m[1]).powi(2)).sqrt();
        let p = out.iter().find(|p| (p.distance - d).abs() < 1e-12).expect("+y image");
        let cos_x = (img_py[0] - m[0]).abs() / d;
        let cos_y = (img_py[1] - m[1]).abs() / d;
        let expect = corner_reflection(cos_y) * corner_transmission(cos_x);
        assert!((p.coefficient - expect).norm() < 1e-12);
    }

    #[test]
    fn wall_impact_reaches_other_mics_across_two_corners() {
        let (g, losses) = setup();
        let tracer = ImageTracer::new(&g, 0, false);
        let mut out = Vec::new();
        let src = SourcePoint::from_impact(&g, Surface::Wall(Wall::MinusX), [-0.13, 0.0, 0.06]);
        let rx = receiver(&g, Wall::PlusX);
        tracer.trace(src, &rx, &losses, &mut out);
        assert_eq!(out.len(), 1);
        let p = out[0];
        assert!((p.distance - (0.06 + 0.26 + 0.04)).abs() < 1e-12);
        let t = corner_transmission(1.0);
        assert!((p.coefficient - t * t).norm() < 1e-12);
        assert!((p.eta - (0.05 * 0.10 + 0.1 * 0.26) / 0.36).abs() < 1e-12);
        // Own mic: direct in the wall, the floor-corner echo, and the rim echo.
        let own = receiver(&g, Wall::MinusX);
        let tracer = ImageTracer::new(&g, 0, true);
        tracer.trace(src, &own, &losses, &mut out);
        assert!((out[0].distance - 0.02).abs() < 1e-12 && out[0].coefficient == Complex64::new(1.0, 0.0));
        assert!((out[1].distance - (0.13 - 0.06 + 0.13 - 0.04)).abs() < 1e-12);
        assert!((out[2].distance - 0.10).abs() < 1e-12);
        assert!(out.iter().all(|p| p.eta == 0.05 || p.reflections == 0));
    }

    #[test]
    fn order_eight_set_is_complete_up_to_the_coverage_radius() {
        let (g, losses) = setup();
        let tracer = ImageTracer::new(&g, 8, false);
        let mut out = Vec::new();
        let rx = receiver(&g, Wall::PlusY);
        let cov = tracer.trace(SourcePoint::Floor([0.03, -0.01]), &rx, &losses, &mut out);
        assert!(cov > 1.0 && cov < 1.6, "{cov}");
        assert!(out.len() > 40 && out.len() < 181, "{}", out.len());
        assert!(out.iter().all(|p| p.distance <= cov && p.reflections <= 8));
        // Energy falls with order: the strongest paths are low order.
        let e0: f64 = out.iter().filter(|p| p.reflections == 0).map(|p| p.coefficient.norm_sqr()).sum();
        assert!(out.iter().all(|p| p.coefficient.norm_sqr() <= e0 + 1e-12));
    }
}
