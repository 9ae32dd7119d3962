//! The block's silhouette in the image: the convex hull of its eight projected corners, as edge
//! lines that let the ray caster skip the pixels the block cannot touch.
//!
//! Hand-written rather than `imageproc::geometry::convex_hull`: imageproc decides every turn on
//! the points rounded to `i32`, and the corners here are sub-pixel `f64` points (a block spans a
//! few dozen pixels), so its hull can keep a corner inside or drop one on it, and the pixels
//! skipped would change; it also allocates, and this runs for every image.

/// Edge lines of the convex hull of the eight projected corners (Andrew's monotone chain), each
/// `(a, b, c)` with `a u + b v + c` the signed distance in pixels, oriented so that the hull lies
/// on its negative side; the first `count` are used, none for a degenerate hull. Fixed-size
/// arrays: no allocation.
pub(crate) fn silhouette_edges(points: &[[f64; 2]; 8]) -> ([[f64; 3]; 8], usize) {
    let (hull, len) = convex_hull(points);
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

/// The convex hull of eight points, in order around it from the leftmost, collinear points
/// dropped: the first `len` entries of the array.
fn convex_hull(points: &[[f64; 2]; 8]) -> ([[f64; 2]; 17], usize) {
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
    (hull, len)
}
