//! Closed-form eigen-analysis of small symmetric matrices: one call per pixel
//! must cost a few hundred flops, not an iterative solver.

use nalgebra::{Matrix3, Vector2, Vector3};

/// Eigenvalues of a symmetric 3x3 matrix, descending (Smith's trigonometric method).
pub fn symmetric3_eigenvalues(a: &Matrix3<f64>) -> [f64; 3] {
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    if p1 == 0.0 {
        let mut d = [a[(0, 0)], a[(1, 1)], a[(2, 2)]];
        d.sort_by(|x, y| y.total_cmp(x));
        return d;
    }
    let q = a.trace() / 3.0;
    let p2 = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = (a - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l1 = q + 2.0 * p * phi.cos();
    let l3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [l1, 3.0 * q - l1 - l3, l3]
}

/// Smallest eigenvalue of a symmetric positive semi-definite 3x3 matrix, by
/// Newton's method on its characteristic polynomial from 0: the polynomial
/// is convex left of trace/3, so the iterates rise monotonically to the root.
/// Few iterations suffice when it is well separated (a surface patch's normal).
pub fn symmetric3_smallest_eigenvalue(a: &Matrix3<f64>) -> f64 {
    let tr = a.trace();
    let c2 = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)] + a[(0, 0)] * a[(2, 2)]
        - a[(0, 2)] * a[(2, 0)]
        + a[(1, 1)] * a[(2, 2)]
        - a[(1, 2)] * a[(2, 1)];
    let det = a.determinant();
    // det(A - x I) = -x^3 + tr x^2 - c2 x + det; the first step from 0 lands
    // on det / c2, and each further one squares the error.
    let mut x = 0.0f64;
    for _ in 0..3 {
        let p = ((-x + tr) * x - c2) * x + det;
        let dp = (-3.0 * x + 2.0 * tr) * x - c2;
        if dp >= 0.0 {
            break; // no root left of the inflection: a degenerate scatter
        }
        let next = x - p / dp;
        if !(next.is_finite()) || next <= x {
            break;
        }
        x = next;
    }
    x
}

/// Unit eigenvector of a symmetric 3x3 matrix for eigenvalue `lambda`: the
/// largest cross product of two rows of (A - lambda I). None when degenerate.
pub fn symmetric3_eigenvector(a: &Matrix3<f64>, lambda: f64) -> Option<Vector3<f64>> {
    let m = a - Matrix3::identity() * lambda;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = candidates
        .iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))?;
    let n = best.norm();
    (n > 1e-300 && n.is_finite()).then(|| best / n)
}

/// Major axis (unit) and eigenvalues (major, minor) of a symmetric 2x2 matrix [[a, b], [b, c]].
pub fn symmetric2_major_axis(a: f64, b: f64, c: f64) -> (Vector2<f64>, f64, f64) {
    let mean = (a + c) / 2.0;
    let diff = ((a - c) / 2.0).hypot(b);
    let (l1, l2) = (mean + diff, mean - diff);
    let axis = if b.abs() > 1e-300 {
        Vector2::new(l1 - c, b).normalize()
    } else if a >= c {
        Vector2::x()
    } else {
        Vector2::y()
    };
    (axis, l1, l2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SymmetricEigen;

    #[test]
    fn closed_form_matches_nalgebra() {
        let m = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 0.01);
        let ours = symmetric3_eigenvalues(&m);
        let mut theirs: Vec<f64> = SymmetricEigen::new(m).eigenvalues.iter().copied().collect();
        theirs.sort_by(|x, y| y.total_cmp(x));
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() < 1e-9, "{ours:?} vs {theirs:?}");
        }
        let v = symmetric3_eigenvector(&m, ours[2]).unwrap();
        assert!((m * v - v * ours[2]).norm() < 1e-9);
        // A surface-like scatter (positive semi-definite, one small eigenvalue).
        let scatter = Matrix3::new(4.0, 1.0, 0.05, 1.0, 3.0, 0.02, 0.05, 0.02, 0.01);
        let exact = symmetric3_eigenvalues(&scatter)[2];
        assert!(exact > 0.0);
        let newton = symmetric3_smallest_eigenvalue(&scatter);
        assert!((newton - exact).abs() < 1e-6 * exact, "{newton} vs {exact}");
    }

    #[test]
    fn major_axis_of_an_elongated_spread() {
        // Points spread along (1, 1): covariance [[1, 0.9], [0.9, 1]].
        let (axis, l1, l2) = symmetric2_major_axis(1.0, 0.9, 1.0);
        assert!((axis.x.abs() - axis.y.abs()).abs() < 1e-12 && axis.x * axis.y > 0.0);
        assert!((l1 - 1.9).abs() < 1e-12 && (l2 - 0.1).abs() < 1e-12);
    }
}
