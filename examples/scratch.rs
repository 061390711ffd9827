use std::path::Path;
fn main() {
    for p in [
        "../shared/data/real/pcl/milk_cartoon_all_small_clorox.pcd",
        "../shared/data/real/pcl/frame_20121214T142255.814212.pcd",
    ] {
        let t = std::time::Instant::now();
        let f = edgegrasp::sensor::read::read_pcd(Path::new(p), None).unwrap();
        println!(
            "{p}: {:?} valid {} color {:?} {:?}",
            f.intrinsics,
            f.depth.iter().filter(|d| d.is_finite()).count(),
            f.color_at(320, 240),
            t.elapsed()
        );
    }
    let f = edgegrasp::sensor::read::read_frame(
        Path::new("../shared/data/real/ucn/000000-color.png"),
        Path::new("../shared/data/real/ucn/000000-depth.png"),
        Path::new("../shared/data/real/ucn/camera_params.json"),
        None,
    )
    .unwrap();
    println!(
        "ucn {:?} valid {} depth@c {:?}",
        f.intrinsics,
        f.depth.iter().filter(|d| d.is_finite()).count(),
        f.depth_at(320, 240)
    );
}
