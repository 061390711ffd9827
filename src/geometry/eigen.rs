//! Closed-form eigen-analysis of small symmetric matrices: one call per pixel
//! must cost a few hundred flops, not an iterative solver.

use nalgebra::{Matrix3, Vector2, Vector3};
use wide::{f32x8, f64x4};

/// A symmetric 3x3 matrix by its six distinct entries (a scatter matrix).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Symmetric3 {
    pub xx: f64,
    pub xy: f64,
    pub xz: f64,
    pub yy: f64,
    pub yz: f64,
    pub zz: f64,
}

impl Symmetric3 {
    pub fn trace(&self) -> f64 {
        self.xx + self.yy + self.zz
    }

    /// The sum of the three principal 2x2 minors (lambda_0 lambda_1 + lambda_0 lambda_2 + lambda_1 lambda_2).
    fn minors(&self) -> f64 {
        self.xx * self.yy - self.xy * self.xy + self.xx * self.zz - self.xz * self.xz
            + self.yy * self.zz
            - self.yz * self.yz
    }

    pub fn determinant(&self) -> f64 {
        self.xx * (self.yy * self.zz - self.yz * self.yz)
            - self.xy * (self.xy * self.zz - self.yz * self.xz)
            + self.xz * (self.xy * self.yz - self.yy * self.xz)
    }

    /// Eigenvalues, descending (Smith's trigonometric method).
    pub fn eigenvalues(&self) -> [f64; 3] {
        let p1 = self.xy * self.xy + self.xz * self.xz + self.yz * self.yz;
        if p1 == 0.0 {
            let mut d = [self.xx, self.yy, self.zz];
            d.sort_by(|x, y| y.total_cmp(x));
            return d;
        }
        let q = self.trace() / 3.0;
        let p2 = (self.xx - q).powi(2) + (self.yy - q).powi(2) + (self.zz - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let b = Symmetric3 {
            xx: (self.xx - q) / p,
            yy: (self.yy - q) / p,
            zz: (self.zz - q) / p,
            xy: self.xy / p,
            xz: self.xz / p,
            yz: self.yz / p,
        };
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let l1 = q + 2.0 * p * phi.cos();
        let l3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        [l1, 3.0 * q - l1 - l3, l3]
    }

    /// Smallest eigenvalue of a positive semi-definite matrix, by Newton's
    /// method on its characteristic polynomial from 0: the polynomial is
    /// convex left of trace/3, so the iterates rise monotonically to the
    /// root. Few iterations suffice when it is well separated (a surface
    /// patch's normal).
    pub fn smallest_eigenvalue(&self) -> f64 {
        let (tr, c2, det) = (self.trace(), self.minors(), self.determinant());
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

    /// The middle eigenvalue, given the smallest: the larger two are the
    /// roots of x^2 - s x + p with s = trace - smallest and
    /// p = minors - smallest s (no trigonometry).
    pub fn middle_eigenvalue(&self, smallest: f64) -> f64 {
        let s = self.trace() - smallest;
        let p = self.minors() - smallest * s;
        let root = (s * s - 4.0 * p).max(0.0).sqrt();
        // The smaller root in the form that does not cancel.
        if s + root > 0.0 {
            2.0 * p / (s + root)
        } else {
            0.0
        }
    }

    /// Unit eigenvector for eigenvalue `lambda`: the largest cross product
    /// of two rows of (A - lambda I). None when degenerate.
    pub fn eigenvector(&self, lambda: f64) -> Option<Vector3<f64>> {
        let r0 = Vector3::new(self.xx - lambda, self.xy, self.xz);
        let r1 = Vector3::new(self.xy, self.yy - lambda, self.yz);
        let r2 = Vector3::new(self.xz, self.yz, self.zz - lambda);
        let (c01, c02, c12) = (r0.cross(&r1), r0.cross(&r2), r1.cross(&r2));
        let (n01, n02, n12) = (c01.norm_squared(), c02.norm_squared(), c12.norm_squared());
        let (best, n2) = if n01 >= n02 && n01 >= n12 {
            (c01, n01)
        } else if n02 >= n12 {
            (c02, n02)
        } else {
            (c12, n12)
        };
        let n = n2.sqrt();
        (n > 1e-300 && n.is_finite()).then(|| best / n)
    }
}

/// Eight symmetric 3x3 matrices side by side, one per f32 lane.
#[derive(Clone, Copy, Debug)]
pub struct Symmetric3x8 {
    pub xx: f32x8,
    pub xy: f32x8,
    pub xz: f32x8,
    pub yy: f32x8,
    pub yz: f32x8,
    pub zz: f32x8,
}

impl Symmetric3x8 {
    /// Two groups of four matrices, each matrix scaled to trace 1 (times
    /// 1 / trace, in f64; a scatter matrix's shape, whose eigenvalues are
    /// then fractions of the spread and fit f32), lanes 0-3 the first group's.
    pub fn of_unit_trace(groups: [&Symmetric3f64x4; 2]) -> Symmetric3x8 {
        let scales = groups.map(|m| f64x4::ONE / m.trace());
        let lanes = |entry: fn(&Symmetric3f64x4) -> f64x4| {
            let scaled = [0, 1].map(|g| (entry(groups[g]) * scales[g]).to_array());
            f32x8::from(std::array::from_fn::<f32, 8, _>(|l| {
                scaled[l / 4][l % 4] as f32
            }))
        };
        Symmetric3x8 {
            xx: lanes(|m| m.xx),
            xy: lanes(|m| m.xy),
            xz: lanes(|m| m.xz),
            yy: lanes(|m| m.yy),
            yz: lanes(|m| m.yz),
            zz: lanes(|m| m.zz),
        }
    }

    /// Per lane, [`Symmetric3::smallest_eigenvalue`] (the same three Newton
    /// steps, a lane stopping where the scalar loop breaks) and
    /// [`Symmetric3::eigenvector`] for it; the vector is NaN where degenerate.
    pub fn smallest_eigenpair(&self) -> (f32x8, [f32x8; 3]) {
        let tr = self.xx + self.yy + self.zz;
        let c2 = self.xx * self.yy - self.xy * self.xy + self.xx * self.zz - self.xz * self.xz
            + self.yy * self.zz
            - self.yz * self.yz;
        let det = self.xx * (self.yy * self.zz - self.yz * self.yz)
            - self.xy * (self.xy * self.zz - self.yz * self.xz)
            + self.xz * (self.xy * self.yz - self.yy * self.xz);
        let (mut x, mut going) = (f32x8::ZERO, f32x8::ZERO.simd_eq(f32x8::ZERO));
        let three = f32x8::splat(3.0);
        for _ in 0..3 {
            let p = ((tr - x) * x - c2) * x + det;
            let dp = (tr * 2.0 - three * x) * x - c2;
            let next = x - p / dp;
            going = going & dp.simd_lt(f32x8::ZERO) & next.simd_gt(x) & next.is_finite();
            x = going.bitselect(next, x);
        }
        let r0 = [self.xx - x, self.xy, self.xz];
        let r1 = [self.xy, self.yy - x, self.yz];
        let r2 = [self.xz, self.yz, self.zz - x];
        let cross = |a: &[f32x8; 3], b: &[f32x8; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let norm2 = |c: &[f32x8; 3]| c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        let (c01, c02, c12) = (cross(&r0, &r1), cross(&r0, &r2), cross(&r1, &r2));
        let (n01, n02, n12) = (norm2(&c01), norm2(&c02), norm2(&c12));
        let first = n01.simd_ge(n02) & n01.simd_ge(n12);
        let second = n02.simd_ge(n12);
        let pick = |k: usize| first.bitselect(c01[k], second.bitselect(c02[k], c12[k]));
        let n2 = first.bitselect(n01, second.bitselect(n02, n12));
        let n = n2.sqrt();
        // Degenerate (or NaN) lanes divide by NaN.
        let n =
            (n.simd_gt(f32x8::splat(1e-30)) & n.is_finite()).bitselect(n, f32x8::splat(f32::NAN));
        (x, [pick(0) / n, pick(1) / n, pick(2) / n])
    }
}

/// Four symmetric 3x3 matrices side by side in f64 lanes: [`Symmetric3`]'s
/// eigenvalue methods with the same operations per lane, so the same bits.
#[derive(Clone, Copy, Debug)]
pub struct Symmetric3f64x4 {
    pub xx: f64x4,
    pub xy: f64x4,
    pub xz: f64x4,
    pub yy: f64x4,
    pub yz: f64x4,
    pub zz: f64x4,
}

impl Symmetric3f64x4 {
    pub fn new(m: [Symmetric3; 4]) -> Symmetric3f64x4 {
        let [xx, xy, xz, yy, yz, zz] = std::array::from_fn(|e| {
            f64x4::from(m.map(|a| [a.xx, a.xy, a.xz, a.yy, a.yz, a.zz][e]))
        });
        Symmetric3f64x4 {
            xx,
            xy,
            xz,
            yy,
            yz,
            zz,
        }
    }

    pub fn trace(&self) -> f64x4 {
        self.xx + self.yy + self.zz
    }

    fn minors(&self) -> f64x4 {
        self.xx * self.yy - self.xy * self.xy + self.xx * self.zz - self.xz * self.xz
            + self.yy * self.zz
            - self.yz * self.yz
    }

    fn determinant(&self) -> f64x4 {
        self.xx * (self.yy * self.zz - self.yz * self.yz)
            - self.xy * (self.xy * self.zz - self.yz * self.xz)
            + self.xz * (self.xy * self.yz - self.yy * self.xz)
    }

    /// Per lane, [`Symmetric3::smallest_eigenvalue`]: the same three Newton
    /// steps, a lane stopping where the scalar loop breaks.
    pub fn smallest_eigenvalue(&self) -> f64x4 {
        let (tr, c2, det) = (self.trace(), self.minors(), self.determinant());
        let (zero, two, minus_three) = (f64x4::ZERO, f64x4::splat(2.0), f64x4::splat(-3.0));
        let (mut x, mut going) = (zero, zero.simd_eq(zero));
        for _ in 0..3 {
            let p = ((-x + tr) * x - c2) * x + det;
            let dp = (minus_three * x + two * tr) * x - c2;
            // The scalar loop breaks on dp >= 0 (not on NaN), then on a
            // step that is not finite or does not rise.
            going &= !dp.simd_ge(zero);
            let next = x - p / dp;
            going &= next.is_finite() & !next.simd_le(x);
            x = going.bitselect(next, x);
        }
        x
    }

    /// Per lane, [`Symmetric3::middle_eigenvalue`].
    pub fn middle_eigenvalue(&self, smallest: f64x4) -> f64x4 {
        let s = self.trace() - smallest;
        let p = self.minors() - smallest * s;
        let root = (s * s - f64x4::splat(4.0) * p).max(f64x4::ZERO).sqrt();
        let larger = s + root;
        larger
            .simd_gt(f64x4::ZERO)
            .bitselect(f64x4::splat(2.0) * p / larger, f64x4::ZERO)
    }
}

impl From<&Matrix3<f64>> for Symmetric3 {
    /// The upper triangle of `a`.
    fn from(a: &Matrix3<f64>) -> Symmetric3 {
        Symmetric3 {
            xx: a[(0, 0)],
            xy: a[(0, 1)],
            xz: a[(0, 2)],
            yy: a[(1, 1)],
            yz: a[(1, 2)],
            zz: a[(2, 2)],
        }
    }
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
        let ours = Symmetric3::from(&m).eigenvalues();
        let mut theirs: Vec<f64> = SymmetricEigen::new(m).eigenvalues.iter().copied().collect();
        theirs.sort_by(|x, y| y.total_cmp(x));
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() < 1e-9, "{ours:?} vs {theirs:?}");
        }
        let v = Symmetric3::from(&m).eigenvector(ours[2]).unwrap();
        assert!((m * v - v * ours[2]).norm() < 1e-9);
        // A surface-like scatter (positive semi-definite, one small eigenvalue).
        let scatter = Matrix3::new(4.0, 1.0, 0.05, 1.0, 3.0, 0.02, 0.05, 0.02, 0.01);
        let scatter = Symmetric3::from(&scatter);
        let [_, mid, exact] = scatter.eigenvalues();
        assert!(exact > 0.0);
        let newton = scatter.smallest_eigenvalue();
        assert!((newton - exact).abs() < 1e-6 * exact, "{newton} vs {exact}");
        let middle = scatter.middle_eigenvalue(newton);
        assert!((middle - mid).abs() < 1e-9 * mid, "{middle} vs {mid}");
    }

    #[test]
    fn eight_lanes_solve_as_the_scalar_method_does() {
        // Surface-like scatters (a tilted plane with some noise), a curved
        // patch and a degenerate line, side by side, then again in the other
        // group of four lanes in the reverse order.
        let planes = [
            Matrix3::new(4.0, 1.0, 0.05, 1.0, 3.0, 0.02, 0.05, 0.02, 0.01),
            Matrix3::new(2.0, -0.3, 0.4, -0.3, 1.0, 0.1, 0.4, 0.1, 0.2),
            Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1e-7),
            Matrix3::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
        ];
        let scalar = planes.map(|m| Symmetric3::from(&m));
        let mut reversed = scalar;
        reversed.reverse();
        let groups = [scalar, reversed].map(Symmetric3f64x4::new);
        let (smallest, vector) =
            Symmetric3x8::of_unit_trace([&groups[0], &groups[1]]).smallest_eigenpair();
        let (smallest, vector) = (smallest.to_array(), vector.map(|c| c.to_array()));
        for l in 0..8 {
            let m = if l < 4 { scalar[l] } else { reversed[l - 4] };
            if l == 3 || l == 4 {
                // Rank one: every row cross product vanishes, so there is no normal.
                assert!(vector[0][l].is_nan(), "lane {l}");
                continue;
            }
            let exact = m.eigenvalues()[2] / m.trace();
            assert!((smallest[l] as f64 - exact).abs() < 1e-6, "lane {l}");
            let v = Vector3::new(vector[0][l], vector[1][l], vector[2][l]).cast::<f64>();
            let truth = m.eigenvector(m.eigenvalues()[2]).unwrap();
            assert!(v.dot(&truth).abs() > 1.0 - 1e-6, "lane {l}: {v} vs {truth}");
        }
    }

    #[test]
    fn four_f64_lanes_give_the_scalar_eigenvalues_to_the_bit() {
        // Scatters of planes, curved patches, near-degenerate and degenerate
        // ones (the Newton loop's early exits), and seeded random ones.
        let mut draw = crate::geometry::centred_draws(7);
        let mut cases = vec![
            Symmetric3::from(&Matrix3::new(
                4.0, 1.0, 0.05, 1.0, 3.0, 0.02, 0.05, 0.02, 0.01,
            )),
            Symmetric3::from(&Matrix3::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)),
            Symmetric3::from(&Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1e-7)),
            Symmetric3::default(),
            Symmetric3 {
                xx: f64::NAN,
                ..Symmetric3::default()
            },
            Symmetric3 {
                xx: 1.0,
                yy: -1.0,
                ..Symmetric3::default()
            },
        ];
        for _ in 0..4000 {
            // A scatter of a random spread: A A^T, sometimes flattened.
            let a = Matrix3::from_fn(|_, _| draw());
            let flat = if draw() > 0.0 { 1e-3 } else { 1.0 };
            let a = a * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, flat));
            cases.push(Symmetric3::from(&(a * a.transpose())));
        }
        for group in cases.chunks(4) {
            let lanes: [Symmetric3; 4] = std::array::from_fn(|l| group[l % group.len()]);
            let wide = Symmetric3f64x4::new(lanes);
            let smallest = wide.smallest_eigenvalue();
            let middle = wide.middle_eigenvalue(smallest).to_array();
            for (l, m) in lanes.iter().enumerate() {
                let s = m.smallest_eigenvalue();
                assert_eq!(smallest.to_array()[l].to_bits(), s.to_bits(), "{m:?}");
                assert_eq!(
                    middle[l].to_bits(),
                    m.middle_eigenvalue(s).to_bits(),
                    "{m:?}"
                );
            }
        }
    }

    #[test]
    fn major_axis_of_an_elongated_spread() {
        // Points spread along (1, 1): covariance [[1, 0.9], [0.9, 1]].
        let (axis, l1, l2) = symmetric2_major_axis(1.0, 0.9, 1.0);
        assert!((axis.x.abs() - axis.y.abs()).abs() < 1e-12 && axis.x * axis.y > 0.0);
        assert!((l1 - 1.9).abs() < 1e-12 && (l2 - 0.1).abs() < 1e-12);
    }
}
