//! The minimum-area bounding rectangle of planar points (Freeman & Shapira
//! 1975: one side of it lies on an edge of the convex hull), for the
//! in-plane axes of a face whose PCA axes are arbitrary (a square).

use nalgebra::Vector2;

/// Convex hull, counter-clockwise, by Andrew's monotone chain; collinear
/// points are dropped. Fewer than three distinct points return themselves.
pub fn convex_hull(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let mut p: Vec<Vector2<f64>> = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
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
