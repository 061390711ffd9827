//! Scenes are reproducible and physically plausible: the same suite and index
//! give byte-identical scene.json and PNGs in separate processes; settled
//! objects are at rest (slower than 1 mm/s) without penetrating more than
//! 2 mm; packed placements are free of overlap; every library object fits
//! the Franka hand's opening one way; scene.xml renders the frame the
//! in-memory scene renders.

use edgegrasp::geometry::collision::Compound;
use edgegrasp::gripper::GripperModel;
use edgegrasp::scene::{Scene, Suite, generate, objects};
use edgegrasp::sim::mujoco::{Data, Model};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use std::path::{Path, PathBuf};
use std::process::Command;

fn suite(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn edgegrasp(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn pose(o: &edgegrasp::scene::SceneObject) -> Isometry3<f64> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(
        o.quat[0], o.quat[1], o.quat[2], o.quat[3],
    ));
    Isometry3::from_parts(Translation3::new(o.pos[0], o.pos[1], o.pos[2]), q)
}

#[test]
fn same_suite_and_index_give_identical_files_in_two_processes() {
    let dir = tempfile::tempdir().unwrap();
    let smoke = suite("smoke.toml");
    for index in 0..3 {
        let mut runs = Vec::new();
        for run in 0..2 {
            let out = dir.path().join(format!("s{index}_{run}"));
            let (code, err) = edgegrasp(&[
                "scene",
                "--suite",
                smoke.to_str().unwrap(),
                "--index",
                &index.to_string(),
                "--out",
                out.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{err}");
            let frame = out.join("frame");
            let (code, err) = edgegrasp(&[
                "render",
                "--scene",
                out.join("scene.json").to_str().unwrap(),
                "--out",
                frame.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{err}");
            runs.push(out);
        }
        for file in [
            "scene.json",
            "scene.xml",
            "frame/color.png",
            "frame/depth.png",
            "frame/depth_clean.png",
            "frame/segmentation.png",
            "frame/camera.json",
        ] {
            let (a, b) = (
                std::fs::read(runs[0].join(file)).unwrap(),
                std::fs::read(runs[1].join(file)).unwrap(),
            );
            assert!(
                a == b,
                "scene {index}: {file} differs between two processes"
            );
        }
    }
}

fn check_at_rest(scene: &Scene) {
    let what = format!("{} scene {}", scene.suite, scene.index);
    assert!(
        scene.settle.at_rest && scene.settle.max_speed < 1e-3,
        "{what}: {:?}",
        scene.settle
    );
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let mut data = Data::new(&model).unwrap();
    for c in data.contacts() {
        assert!(
            c.dist > -0.002,
            "{what}: contact {} / {} penetrates {:.1} mm",
            c.geom1,
            c.geom2,
            -c.dist * 1e3
        );
    }
    // Released from the saved poses, nothing moves by a millimetre.
    data.step_for(0.2).unwrap();
    for (k, o) in scene.objects.iter().enumerate() {
        let moved = nalgebra::Vector3::from(data.body_pos(k + 1)) - nalgebra::Vector3::from(o.pos);
        assert!(
            moved.norm() < 1e-3,
            "{what}: {} moved {:.2} mm after settling",
            o.def.name,
            moved.norm() * 1e3
        );
    }
}

#[test]
fn settled_scenes_are_at_rest_without_deep_penetration() {
    let smoke = Suite::from_file(&suite("smoke.toml")).unwrap();
    for index in 0..smoke.len() {
        check_at_rest(&generate::generate(&smoke, index).unwrap());
    }
    let nightly = Suite::from_file(&suite("nightly.toml")).unwrap();
    // Scenes 100-179 are packed, 180-239 piles.
    for index in [120, 190, 210] {
        let scene = generate::generate(&nightly, index).unwrap();
        assert!(
            scene.objects.len() >= 3,
            "nightly {index}: {} objects",
            scene.objects.len()
        );
        check_at_rest(&scene);
    }
}

/// Pile 20 of this suite diverged (BADQACC) within 0.07 s when the
/// drop box's walls were boxes; with the walls as planes it settles, every
/// object kept, at rest without deep contacts.
#[test]
fn a_pile_that_diverged_in_a_box_of_wall_boxes_settles_at_rest() {
    let suite = Suite::from_toml(
        "name = \"pile5\"\nseed = 11\n[[groups]]\nmode = \"pile\"\nscenes = 32\nobjects = 5\nobject_set = [\"paper\", \"primitives\"]\n",
    )
    .unwrap();
    let scene = generate::generate(&suite, 20).unwrap();
    assert_eq!(scene.objects.len(), 5, "removed: {:?}", scene.removed);
    check_at_rest(&scene);
}

#[test]
fn packed_placements_are_free_of_overlap() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let defs: Vec<_> = objects::paper_objects()
        .into_iter()
        .chain((0..6).map(|k| objects::random_primitive(&mut rng, k)))
        .collect();
    let (placed, unplaced) = generate::place_packed(defs, &mut rng);
    assert!(
        placed.len() >= 12,
        "only {} of 16 placed ({unplaced:?})",
        placed.len()
    );
    let shapes: Vec<Compound> = placed.iter().map(|o| o.def.shape()).collect();
    for i in 0..placed.len() {
        assert!(placed[i].pos[2] > 0.0);
        for j in 0..i {
            assert!(
                !shapes[i].near(&pose(&placed[i]), &shapes[j], &pose(&placed[j]), 0.0),
                "{} overlaps {}",
                placed[i].def.name,
                placed[j].def.name
            );
        }
    }
}

#[test]
fn every_library_object_fits_the_franka_hand_one_way() {
    let d = GripperModel::franka_hand().max_opening;
    // None is too wide on purpose; list any that were here.
    let too_wide: Vec<String> = objects::paper_objects()
        .into_iter()
        .filter(|o| {
            let (lo, hi) = o.bounds();
            (hi - lo).min() > d
        })
        .map(|o| o.name)
        .collect();
    assert!(
        too_wide.is_empty(),
        "objects wider than {d} m in every direction: {too_wide:?}"
    );
    assert_eq!(objects::paper_objects().len(), 10);
    let table_coloured = objects::paper_objects()
        .iter()
        .filter(|o| o.parts.iter().all(|p| p.rgba == objects::TABLE_RGBA))
        .count();
    let striped = objects::paper_objects()
        .iter()
        .filter(|o| o.parts.len() >= 3 && o.parts.windows(2).all(|w| w[0].rgba != w[1].rgba))
        .count();
    assert!(table_coloured >= 1 && striped >= 1);
}

#[test]
fn scene_xml_renders_the_same_frame_as_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let smoke = Suite::from_file(&suite("smoke.toml")).unwrap();
    let scene = generate::generate(&smoke, 2).unwrap();
    scene.write(dir.path()).unwrap();
    let view = scene.render().unwrap();
    let out = dir.path().join("from_xml");
    let xml = dir.path().join("scene.xml");
    let (code, err) = edgegrasp(&[
        "render",
        "--mjcf",
        xml.to_str().unwrap(),
        "--camera",
        "camera",
        "--hide",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let color = image::open(out.join("color.png"))
        .unwrap()
        .into_rgb8()
        .into_raw();
    assert!(color == view.clean.frame.color, "colour differs");
    let depth = image::open(out.join("depth.png"))
        .unwrap()
        .into_luma16()
        .into_raw();
    assert!(
        depth == edgegrasp::sensor::frame::depth_to_mm(&view.clean.frame.depth),
        "depth differs"
    );
    let loaded = Scene::from_file(&dir.path().join("scene.json")).unwrap();
    assert_eq!(loaded, scene);
}

#[test]
fn bad_suites_exit_2_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(suite("smoke.toml")).unwrap();
    let cases = [
        (
            "unknown_key.toml",
            good.replacen(
                "mode = \"single\"",
                "mode = \"single\"\ncolour = \"red\"",
                1,
            ),
            "colour",
        ),
        (
            "zero.toml",
            good.replacen("objects = 2", "objects = 0", 1),
            "objects",
        ),
        (
            "unknown_object.toml",
            good.replacen("\"glue_bottle\"", "\"teapot\"", 1),
            "teapot",
        ),
        (
            "unknown_camera.toml",
            good.replacen(
                "mode = \"pile\"",
                "mode = \"pile\"\ncamera = \"kinect_v3\"",
                1,
            ),
            "camera",
        ),
        (
            "unknown_gripper.toml",
            good.replacen(
                "mode = \"pile\"",
                "mode = \"pile\"\ngripper = \"barrett\"",
                1,
            ),
            "gripper",
        ),
        (
            "unknown_mode.toml",
            good.replacen("mode = \"pile\"", "mode = \"heap\"", 1),
            "mode",
        ),
    ];
    for (name, text, key) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let out = dir.path().join("out");
        let (code, err) = edgegrasp(&[
            "scene",
            "--suite",
            path.to_str().unwrap(),
            "--index",
            "0",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(
            err.contains(name) && err.contains(key) && err.trim_end().lines().count() == 1,
            "{name}: {err}"
        );
        assert!(!Path::new(&out).exists());
    }
}
