//! Poses, frames and the small linear algebra of the detector. Names carry
//! their frames: `world_from_camera` maps camera coordinates to world coordinates.

pub mod collision;
pub mod eigen;
pub mod line;
pub mod rectangle;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The 4-neighbours of pixel `i` on a `w` x `h` grid (left, right, up, down).
pub fn neighbours4(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (u, v) = (i % w, i / w);
    [
        (u > 0).then(|| i - 1),
        (u + 1 < w).then(|| i + 1),
        (v > 0).then(|| i - w),
        (v + 1 < h).then(|| i + w),
    ]
    .into_iter()
    .flatten()
}

/// The eight corners of the axis-aligned box [lo, hi]; bit k of the index
/// picks hi on axis k.
pub fn box_corners(lo: Vector3<f64>, hi: Vector3<f64>) -> [Vector3<f64>; 8] {
    std::array::from_fn(|i| {
        Vector3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// A rotation from a quaternion stored (w, x, y, z), as MJCF and scene.json store it.
pub fn quat_wxyz(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// A pose from a position and a (w, x, y, z) quaternion.
pub fn pose_wxyz(pos: [f64; 3], quat: [f64; 4]) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(Vector3::from(pos)), quat_wxyz(quat))
}

/// A uniform draw in [0, 1) from a random stream: the top 53 bits of a u64.
pub fn uniform(rng: &mut impl rand_chacha::rand_core::Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// SplitMix64's increment (the golden ratio in 64 bits).
pub const SPLITMIX_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64 (Steele, Lea, Flood 2014): the output for state `x`, a
/// portable seeded hash of a counter.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(SPLITMIX_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seeded draws in [-0.5, 0.5] from a SplitMix64 stream: the tests' random inputs.
#[cfg(test)]
pub(crate) fn centred_draws(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(SPLITMIX_GAMMA);
        splitmix64(state) as f64 / u64::MAX as f64 - 0.5
    }
}

/// The pose of a camera in OpenCV axes (x right, y down, z forward) from a
/// MuJoCo camera frame (x right, y up, looking along -z): both flip y and z.
pub fn world_from_camera_opencv(pos: [f64; 3], rot_row_major: [f64; 9]) -> Isometry3<f64> {
    let r_mj = Matrix3::from_row_slice(&rot_row_major);
    let flip = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    let rotation = Rotation3::from_matrix(&(r_mj * flip));
    Isometry3::from_parts(
        Translation3::from(Vector3::from(pos)),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

/// A pose as a 4x4 homogeneous matrix, row-major (the layout of `camera.json`).
pub fn to_row_major_4x4(pose: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let m = pose.to_homogeneous();
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opencv_camera_looks_along_mujoco_minus_z() {
        // A MuJoCo camera with identity orientation looks down the world -z axis.
        let pose = world_from_camera_opencv(
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        );
        let forward = pose.rotation * Vector3::z();
        let down = pose.rotation * Vector3::y();
        assert!((forward - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((down - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        let m = to_row_major_4x4(&pose);
        assert_eq!(m[2][3], 1.0);
        assert_eq!(m[3], [0.0, 0.0, 0.0, 1.0]);
    }
}
