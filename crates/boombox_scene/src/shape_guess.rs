//! [`guess_shape`]: a block's shape read from the size of its footprint — the rectangle of its mask
//! on the floor — against the box's known blocks ([`BlockSizes`]).

use boombox_core::{BlockSizes, Face, Shape};
use serde::Serialize;

/// The block's shape read from the size of its mask: the known block whose lying footprint is
/// nearest (in log size) to the mask's rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShapeGuess {
    /// The nearest known block.
    pub shape: Shape,
    /// How well the rectangle fits it: exp(-distance in log size), 1 for an exact fit.
    pub fit: f64,
    /// The block's face pointing up for that footprint (+z: lying on its -z face; the first of
    /// faces that look alike from above).
    pub up: Face,
}

/// The footprints (long side, short side) of a block of `size` with each of its faces +z, +y, +x
/// pointing up, metres, with that face.
fn footprints(size: [f64; 3]) -> [([f64; 2], Face); 3] {
    let [a, b, c] = size;
    let pair = |p: f64, q: f64| [p.max(q), p.min(q)];
    [(pair(a, b), Face::PlusZ), (pair(a, c), Face::PlusY), (pair(b, c), Face::PlusX)]
}

/// The block of `blocks` whose footprint on any of its faces lies nearest (the distance of the
/// logs of the long and the short sides) to a rectangle of `length` x `width` m; `None` unless
/// both sides are > 0. `blocks` must be valid ([`BlockSizes::validate`]).
pub fn guess_shape(length: f64, width: f64, blocks: &BlockSizes) -> Option<ShapeGuess> {
    if !(length > 0.0 && width > 0.0) {
        return None;
    }
    let (long, short) = (length.max(width), length.min(width));
    Shape::ALL
        .into_iter()
        .flat_map(|shape| footprints(blocks.get(shape)).map(|f| (shape, f)))
        .map(|(shape, ([l, s], up))| (shape, up, (long / l).ln().hypot((short / s).ln())))
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .map(|(shape, up, distance)| ShapeGuess { shape, fit: (-distance).exp(), up })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_guess_picks_the_nearest_footprint() {
        let blocks = BlockSizes::default();
        let guess = |l, w| guess_shape(l, w, &blocks).map(|g| g.shape);
        assert_eq!(guess(0.025, 0.025), Some(Shape::Cube));
        assert_eq!(guess(0.048, 0.024), Some(Shape::SmallCuboid));
        assert_eq!(guess(0.024, 0.095), Some(Shape::LargeCuboid));
        let exact = guess_shape(0.10, 0.025, &blocks).map(|g| g.fit);
        assert!(exact.is_some_and(|f| (f - 1.0).abs() < 1e-12), "{exact:?}");
        let far = guess_shape(0.20, 0.10, &blocks).map(|g| g.fit);
        assert!(far.is_some_and(|f| f < 0.3), "{far:?}");
        assert_eq!(guess_shape(0.0, 0.02, &blocks), None);
        // The face: a cube lies on +z (the first of its alike faces); a cuboid on its end stands on x.
        assert_eq!(guess_shape(0.025, 0.025, &blocks).map(|g| g.up), Some(Face::PlusZ));
        let end = BlockSizes { large_cuboid: [0.1, 0.03, 0.02], ..blocks };
        assert_eq!(guess_shape(0.03, 0.02, &end).map(|g| (g.shape, g.up)), Some((Shape::LargeCuboid, Face::PlusX)));
        assert_eq!(guess_shape(0.1, 0.02, &end).map(|g| (g.shape, g.up)), Some((Shape::LargeCuboid, Face::PlusY)));
        assert_eq!(guess_shape(f64::NAN, 0.02, &blocks), None);
    }

    #[test]
    fn the_box_blocks_decide() {
        // A box whose "large cuboid" is a 20 x 5 cm slab: a 10 x 2.5 cm footprint is no longer it.
        let blocks = BlockSizes { large_cuboid: [0.2, 0.05, 0.01], ..BlockSizes::default() };
        assert_eq!(guess_shape(0.10, 0.025, &blocks).map(|g| g.shape), Some(Shape::SmallCuboid));
        let slab = guess_shape(0.2, 0.05, &blocks).expect("a guess");
        assert_eq!(slab.shape, Shape::LargeCuboid);
        assert!((slab.fit - 1.0).abs() < 1e-12, "{slab:?}");
    }
}
