//! The minimum-area bounding rectangle of planar points (Freeman & Shapira
//! 1975: one side of it lies on an edge of the convex hull), for the
//! in-plane axes of a face whose PCA axes are arbitrary (a square).

use nalgebra::Vector2;

/// Convex hull, counter-clockwise, by Andrew's monotone chain; collinear
/// points are dropped. Fewer than three distinct points return themselves.
/// The chain sorts only [`hull_candidates`]: a face of a few hundred
/// thousand pixels has a few dozen hull vertices, and sorting them all was
/// most of a frame's segmentation time.
pub fn convex_hull(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    monotone_chain(hull_candidates(points))
}

/// The points that may lie on the convex hull: all but those inside a
/// polygon of the points' own extremes along eight directions (Akl &
/// Toussaint 1978) by more than a margin a million times the rounding of
/// its edge tests, so that no point the chain could keep is dropped. A
/// polygon of any of the points lies inside their hull, so the extremes
/// are those of every `SUBSAMPLE`th point.
fn hull_candidates(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    const SUBSAMPLE: usize = 8;
    // Directions counter-clockwise from +x, 45 degrees apart.
    let along = |p: &Vector2<f64>| {
        let (x, y) = (p.x, p.y);
        [x, x + y, y, y - x, -x, -x - y, -y, x - y]
    };
    let Some(first) = points.first() else {
        return Vec::new();
    };
    let (mut best, mut extreme) = (along(first), [*first; 8]);
    for p in points.iter().step_by(SUBSAMPLE) {
        for (k, d) in along(p).into_iter().enumerate() {
            if d > best[k] {
                (best[k], extreme[k]) = (d, *p);
            }
        }
    }
    let mut corners: Vec<Vector2<f64>> = extreme.to_vec();
    corners.dedup();
    while corners.len() > 1 && corners.first() == corners.last() {
        corners.pop();
    }
    if corners.len() < 3 {
        return points.to_vec();
    }
    // A point inside the polygon is no farther out than its corners.
    let span = corners
        .iter()
        .fold(0.0f64, |m, p| m.max(p.x.abs()).max(p.y.abs()));
    let margin = 1e-9 * span * span;
    // Edge k, corner a to b, as its inner half-plane n . q > c (n: a -> b
    // turned left); eight edges, the first repeated where there are fewer.
    let (mut nx, mut ny, mut c) = ([0.0f64; 8], [0.0f64; 8], [0.0f64; 8]);
    for (k, a) in corners.iter().enumerate() {
        let b = corners[(k + 1) % corners.len()];
        (nx[k], ny[k]) = (a.y - b.y, b.x - a.x);
        c[k] = nx[k] * a.x + ny[k] * a.y;
    }
    for k in corners.len()..8 {
        (nx[k], ny[k], c[k]) = (nx[0], ny[0], c[0]);
    }
    let inside = |q: &Vector2<f64>| {
        let mut all = true;
        for k in 0..8 {
            all &= nx[k] * q.x + ny[k] * q.y - c[k] > margin;
        }
        all
    };
    points.iter().copied().filter(|q| !inside(q)).collect()
}

/// (a - o) x (b - o): positive where o, a, b turn counter-clockwise.
fn cross(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Andrew's monotone chain over these points.
fn monotone_chain(mut p: Vec<Vector2<f64>>) -> Vec<Vector2<f64>> {
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * p.len());
    for pass in [&p[..], &p.iter().rev().copied().collect::<Vec<_>>()[..]] {
        let start = hull.len();
        for q in pass {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop(); // the last point starts the other chain
    }
    hull
}

/// The unit direction of one side of the minimum-area rectangle enclosing
/// `points` (the other side is its perpendicular); None for fewer than three
/// points not on one line.
pub fn min_area_rectangle_axis(points: &[Vector2<f64>]) -> Option<Vector2<f64>> {
    let hull = convex_hull(points);
    if hull.len() < 3 {
        return None;
    }
    let mut best: Option<(f64, Vector2<f64>)> = None;
    for (k, p) in hull.iter().enumerate() {
        let Some(u) = (hull[(k + 1) % hull.len()] - p).try_normalize(1e-12) else {
            continue;
        };
        let v = Vector2::new(-u.y, u.x);
        let (mut lo, mut hi) = (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN));
        for q in &hull {
            let c = Vector2::new(q.dot(&u), q.dot(&v));
            lo = lo.inf(&c);
            hi = hi.sup(&c);
        }
        let area = (hi.x - lo.x) * (hi.y - lo.y);
        if best.is_none_or(|(a, _)| area < a) {
            best = Some((area, u));
        }
    }
    best.map(|(_, u)| u)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotated_square(angle: f64, half: f64) -> Vec<Vector2<f64>> {
        let (s, c) = angle.sin_cos();
        let mut pts = Vec::new();
        for i in -10..=10 {
            for j in -10..=10 {
                let (x, y) = (half * i as f64 / 10.0, half * j as f64 / 10.0);
                pts.push(Vector2::new(c * x - s * y, s * x + c * y));
            }
        }
        pts
    }

    /// Point sets of the shapes faces take: uniform squares and discs,
    /// Gaussian blobs, grids (whole rows of collinear points, exact ties),
    /// rotated, noisy and far from the origin.
    fn point_sets() -> Vec<Vec<Vector2<f64>>> {
        use rand_chacha::ChaCha8Rng;
        use rand_chacha::rand_core::SeedableRng;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut uniform = move || crate::geometry::uniform(&mut rng);
        let mut sets = Vec::new();
        for n in [3, 10, 1000, 50_000] {
            let square = (0..n).map(|_| Vector2::new(uniform() - 0.5, uniform() * 0.3));
            sets.push(square.collect());
            let disc = (0..n).map(|_| {
                let (r, t) = (uniform().sqrt() * 0.2, uniform() * std::f64::consts::TAU);
                Vector2::new(r * t.cos(), r * t.sin())
            });
            sets.push(disc.collect());
            let blob = (0..n).map(|_| {
                let (r, t) = ((-2.0 * (1.0 - uniform()).ln()).sqrt(), uniform() * 6.3);
                Vector2::new(0.05 * r * t.cos() + 3.0, 0.02 * r * t.sin() - 1.0)
            });
            sets.push(blob.collect());
        }
        for angle in [0.0, 0.3, std::f64::consts::FRAC_PI_4] {
            sets.push(rotated_square(angle, 0.1));
            let noisy = rotated_square(angle, 0.1)
                .into_iter()
                .map(|p| p + Vector2::new(uniform() - 0.5, uniform() - 0.5) * 1e-4);
            sets.push(noisy.collect());
        }
        let far = rotated_square(0.2, 0.05)
            .into_iter()
            .map(|p| p + Vector2::new(40.0, -7.0));
        sets.push(far.collect());
        sets
    }

    #[test]
    fn the_hull_of_the_candidates_is_the_hull_of_all_points() {
        for (k, points) in point_sets().into_iter().enumerate() {
            let all = monotone_chain(points.clone());
            assert_eq!(
                convex_hull(&points),
                all,
                "set {k} of {} points",
                points.len()
            );
        }
    }

    #[test]
    fn the_candidates_leave_out_the_inside_of_a_large_face() {
        let sets = point_sets();
        let square = &sets[9]; // 50 000 uniform points in a rectangle
        assert_eq!(square.len(), 50_000);
        let kept = hull_candidates(square).len();
        assert!(kept < square.len() / 20, "{kept} of {} kept", square.len());
    }

    #[test]
    fn the_hull_of_a_grid_is_its_four_corners() {
        let hull = convex_hull(&rotated_square(0.0, 1.0));
        assert_eq!(hull.len(), 4);
    }

    #[test]
    fn a_rotated_square_gives_its_side_direction() {
        for angle in [0.0f64, 0.2, 0.7, 1.1] {
            let u = min_area_rectangle_axis(&rotated_square(angle, 0.025)).unwrap();
            // Either side, either sign: the angle modulo 90 degrees.
            let got = u.y.atan2(u.x).rem_euclid(std::f64::consts::FRAC_PI_2);
            let want = angle.rem_euclid(std::f64::consts::FRAC_PI_2);
            let diff = (got - want).abs();
            assert!(
                diff.min(std::f64::consts::FRAC_PI_2 - diff) < 1e-9,
                "{angle}: {got}"
            );
        }
    }

    #[test]
    fn collinear_points_have_no_rectangle() {
        let line: Vec<_> = (0..5)
            .map(|i| Vector2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert!(min_area_rectangle_axis(&line).is_none());
    }
}
