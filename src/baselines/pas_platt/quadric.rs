//! The local frame of Pas & Platt (ISRR 2015, "Using geometry to detect grasp
//! poses in 3D point clouds", Sec. IV-A): a quadric fitted to a point's
//! neighbourhood by Taubin's method (Taubin 1991: minimise the algebraic
//! error over the gradient's magnitude, a generalised eigenproblem), giving
//! the surface normal and the principal curvature directions there.

use nalgebra::{DMatrix, Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};

/// A quadric x^T A x + b^T x + c = 0 about a centre point.
#[derive(Clone, Debug)]
pub struct Quadric {
    centre: Vector3<f64>,
    /// Coordinates are (p - centre) / scale, for conditioning.
    scale: f64,
    a: Matrix3<f64>,
    b: Vector3<f64>,
}

/// The Darboux frame at a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalFrame {
    /// Outward surface normal, facing the viewpoint.
    pub normal: Vector3<f64>,
    /// The direction of least curvature in the surface (a cylinder's axis).
    pub curvature_axis: Vector3<f64>,
    /// The direction of greatest curvature (normal x axis completes the frame).
    pub binormal: Vector3<f64>,
    /// The two principal curvatures (1/m), greatest magnitude first.
    pub curvatures: [f64; 2],
}

type Row10 = SVector<f64, 10>;

/// The monomials of a point and their gradients (x, y, z derivatives).
fn monomials(p: &Vector3<f64>) -> (Row10, [Row10; 3]) {
    let (x, y, z) = (p.x, p.y, p.z);
    let l = Row10::from_column_slice(&[x * x, y * y, z * z, x * y, x * z, y * z, x, y, z, 1.0]);
    let gx = Row10::from_column_slice(&[2.0 * x, 0.0, 0.0, y, z, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let gy = Row10::from_column_slice(&[0.0, 2.0 * y, 0.0, x, 0.0, z, 0.0, 1.0, 0.0, 0.0]);
    let gz = Row10::from_column_slice(&[0.0, 0.0, 2.0 * z, 0.0, x, y, 0.0, 0.0, 1.0, 0.0]);
    (l, [gx, gy, gz])
}

impl Quadric {
    /// Taubin's fit to `points` (at least 10, not all on a line) about
    /// `centre`; None where the problem is degenerate.
    pub fn fit(points: &[Vector3<f64>], centre: Vector3<f64>) -> Option<Quadric> {
        if points.len() < 10 {
            return None;
        }
        let scale = points
            .iter()
            .map(|p| (p - centre).norm())
            .fold(0.0, f64::max)
            .max(1e-9);
        let mut m = SMatrix::<f64, 10, 10>::zeros();
        let mut n = SMatrix::<f64, 10, 10>::zeros();
        for p in points {
            let (l, g) = monomials(&((p - centre) / scale));
            m += l * l.transpose();
            for gk in &g {
                n += gk * gk.transpose();
            }
        }
        // The constant term has no gradient: eliminate it (c = -m12 . v / m22)
        // and solve the 9 x 9 generalised problem M' v = lambda N v.
        let m22 = m[(9, 9)];
        let m12 = m.fixed_view::<9, 1>(0, 9).into_owned();
        let reduced = m.fixed_view::<9, 9>(0, 0) - m12 * m12.transpose() / m22;
        let n9 = n.fixed_view::<9, 9>(0, 0).into_owned();
        let chol = n9.cholesky()?;
        let l_inv = chol.l().try_inverse()?;
        let c = l_inv * reduced * l_inv.transpose();
        let eig = SymmetricEigen::new(DMatrix::from_iterator(9, 9, c.iter().copied()));
        let k = eig.eigenvalues.imin();
        let w = SVector::<f64, 9>::from_iterator(eig.eigenvectors.column(k).iter().copied());
        let v = l_inv.transpose() * w;
        let a = Matrix3::new(
            v[0],
            v[3] / 2.0,
            v[4] / 2.0,
            v[3] / 2.0,
            v[1],
            v[5] / 2.0,
            v[4] / 2.0,
            v[5] / 2.0,
            v[2],
        );
        let b = Vector3::new(v[6], v[7], v[8]);
        v.iter().all(|x| x.is_finite()).then_some(Quadric {
            centre,
            scale,
            a,
            b,
        })
    }

    /// The Darboux frame at `p` (a point on or near the surface), its normal
    /// turned towards `viewpoint`.
    pub fn frame_at(&self, p: Vector3<f64>, viewpoint: Vector3<f64>) -> Option<LocalFrame> {
        let q = (p - self.centre) / self.scale;
        let grad = 2.0 * self.a * q + self.b;
        let g = grad.norm();
        if !(g.is_finite() && g > 1e-12) {
            return None;
        }
        let mut normal = grad / g;
        if normal.dot(&(viewpoint - p)) < 0.0 {
            normal = -normal;
        }
        // Shape operator: the Hessian projected into the tangent plane, over
        // the gradient's magnitude (sign-free: only the directions are used).
        let proj = Matrix3::identity() - normal * normal.transpose();
        let shape = proj * (2.0 * self.a) * proj / (g * self.scale);
        let eig = SymmetricEigen::new(shape);
        // The eigenvector along the normal (eigenvalue 0) is the one most
        // aligned with it; the other two are the principal directions.
        let along_normal = (0..3)
            .max_by(|&i, &j| {
                let ni = eig.eigenvectors.column(i).dot(&normal).abs();
                let nj = eig.eigenvectors.column(j).dot(&normal).abs();
                ni.total_cmp(&nj)
            })
            .expect("three eigenvectors");
        let mut tangent: Vec<(f64, Vector3<f64>)> = (0..3)
            .filter(|&i| i != along_normal)
            .map(|i| (eig.eigenvalues[i], eig.eigenvectors.column(i).into_owned()))
            .collect();
        tangent.sort_by(|x, y| y.0.abs().total_cmp(&x.0.abs()));
        let axis = (tangent[1].1 - normal * tangent[1].1.dot(&normal)).try_normalize(1e-9)?;
        let binormal = normal.cross(&axis);
        Some(LocalFrame {
            normal,
            curvature_axis: axis,
            binormal,
            curvatures: [tangent[0].0, tangent[1].0],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::SeedableRng;

    fn noisy(rng: &mut ChaCha8Rng, p: Vector3<f64>, sigma: f64) -> Vector3<f64> {
        let mut u = || crate::geometry::uniform(rng) - 0.5;
        p + Vector3::new(u(), u(), u()) * (sigma * 12f64.sqrt())
    }

    fn angle(a: Vector3<f64>, b: Vector3<f64>) -> f64 {
        a.normalize()
            .dot(&b.normalize())
            .abs()
            .min(1.0)
            .acos()
            .to_degrees()
    }

    /// A patch of a surface seen from +z, 1 cm across, with 0.3 mm noise.
    fn patch(surface: impl Fn(f64, f64) -> Vector3<f64>) -> Vec<Vector3<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut pts = Vec::new();
        for i in -6..=6 {
            for j in -6..=6 {
                let (s, t) = (i as f64 * 0.0015, j as f64 * 0.0015);
                pts.push(noisy(&mut rng, surface(s, t), 0.0003));
            }
        }
        pts
    }

    const VIEW: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

    #[test]
    fn a_plane_gives_its_normal() {
        let n = Vector3::new(0.2, -0.1, 1.0).normalize();
        let (u, v) = (
            n.cross(&Vector3::x()).normalize(),
            n.cross(&n.cross(&Vector3::x())).normalize(),
        );
        let pts = patch(|s, t| u * s + v * t);
        let f = Quadric::fit(&pts, Vector3::zeros())
            .unwrap()
            .frame_at(Vector3::zeros(), VIEW)
            .unwrap();
        assert!(angle(f.normal, n) < 2.0, "{}", angle(f.normal, n));
        assert!(f.normal.dot(&VIEW) > 0.0);
    }

    #[test]
    fn a_sphere_gives_the_radial_normal() {
        let r = 0.03;
        let at = Vector3::new(0.3, 0.4, 0.866).normalize() * r;
        let (u, v) = (
            at.cross(&Vector3::x()).normalize(),
            at.cross(&at.cross(&Vector3::x())).normalize(),
        );
        // Points on the sphere around `at`, by the angle along u and v.
        let pts = patch(|s, t| (at + u * s + v * t).normalize() * r);
        let f = Quadric::fit(&pts, at)
            .unwrap()
            .frame_at(at, at * 10.0)
            .unwrap();
        assert!(angle(f.normal, at) < 2.0, "{}", angle(f.normal, at));
        // Both principal curvatures are 1/r.
        for k in f.curvatures {
            assert!((k.abs() - 1.0 / r).abs() < 0.25 / r, "{:?}", f.curvatures);
        }
    }

    #[test]
    fn a_cylinder_gives_its_axis_as_the_curvature_axis() {
        let r = 0.02;
        let axis = Vector3::new(1.0, 0.5, 0.2).normalize();
        let across = axis.cross(&Vector3::z()).normalize();
        let up = across.cross(&axis).normalize();
        // Around the point at angle 20 deg from `up` on the cylinder's side.
        let point = |phi: f64, along: f64| (up * phi.cos() + across * phi.sin()) * r + axis * along;
        let phi0 = 20f64.to_radians();
        let pts = patch(|s, t| point(phi0 + s / r, t));
        let at = point(phi0, 0.0);
        let f = Quadric::fit(&pts, at)
            .unwrap()
            .frame_at(at, at * 20.0)
            .unwrap();
        let radial = up * phi0.cos() + across * phi0.sin();
        assert!(
            angle(f.normal, radial) < 2.0,
            "normal {}",
            angle(f.normal, radial)
        );
        assert!(
            angle(f.curvature_axis, axis) < 5.0,
            "axis {}",
            angle(f.curvature_axis, axis)
        );
        // Curved across, straight along (a patch this small fixes the
        // curvatures' ratio better than their size).
        assert!(
            f.curvatures[0].abs() > 5.0 * f.curvatures[1].abs(),
            "{:?}",
            f.curvatures
        );
    }
}
