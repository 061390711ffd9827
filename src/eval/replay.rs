//! `edgegrasp replay`: one hypothesis of a scene's frame executed again in
//! one engine or both, with the trajectories of every object and of the
//! hand (`trajectory_ENGINE.csv`, a sample every 20 ms) and five frames of
//! each trial rendered by MuJoCo's renderer with that engine's poses
//! applied, so a disagreement between the engines can be looked at.

use super::engines::Engine;
use super::run::{EvalConfig, detect, grasp_and_target};
use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::sim::mujoco::{Data, Model, ObjectKind, RenderOptions, Renderer};
use crate::sim::trial::{Trajectory, run_trial_recorded};
use std::path::Path;

/// Interval of the recorded poses (s).
pub const SAMPLE_S: f64 = 0.02;
/// Frames rendered per trial, evenly over it.
pub const FRAMES: usize = 5;

/// `trajectory_ENGINE.csv`: one row per body and sample.
fn trajectory_csv(t: &Trajectory) -> Result<Vec<u8>> {
    let output = |e: csv::Error| Error::Output(format!("CSV: {e}"));
    let mut csv = csv::Writer::from_writer(Vec::new());
    csv.write_record(["t", "body", "x", "y", "z", "qw", "qx", "qy", "qz"])
        .map_err(output)?;
    for (time, poses) in &t.samples {
        for (name, p, q) in poses {
            let mut record = vec![format!("{time:.3}"), name.clone()];
            record.extend(p.iter().chain(q).map(|v| format!("{v:.6}")));
            csv.write_record(&record).map_err(output)?;
        }
    }
    csv.into_inner()
        .map_err(|e| Error::Output(format!("CSV: {e}")))
}

/// The scene's camera view (hand shown) with the bodies at one sample's poses.
fn render_sample(
    model: &Model,
    renderer: &mut Renderer<'_>,
    poses: &[crate::sim::trial::BodyPose],
) -> Result<Vec<u8>> {
    let mut data = Data::new(model)?;
    let pose_of = |name: &str| poses.iter().find(|(n, _, _)| n == name);
    // Object bodies come first in the scene's MJCF, one free joint each.
    let mut k = 0;
    while let Some((_, p, q)) = pose_of(&format!("obj_{k}")) {
        data.qpos_mut()[7 * k..7 * k + 3].copy_from_slice(p);
        data.qpos_mut()[7 * k + 3..7 * k + 7].copy_from_slice(q);
        k += 1;
    }
    if let (Some(joint), Some((_, p, q))) = (
        model.id(ObjectKind::Joint, "gripper_free"),
        pose_of("gripper_base"),
    ) {
        let at = model.joint_qpos_address(joint);
        data.qpos_mut()[at..at + 3].copy_from_slice(p);
        data.qpos_mut()[at + 3..at + 7].copy_from_slice(q);
        for side in ["plus", "minus"] {
            let finger = pose_of(&format!("gripper_finger_{side}"));
            let slide = model.id(ObjectKind::Joint, &format!("gripper_slide_{side}"));
            if let (Some((_, f, _)), Some(slide)) = (finger, slide) {
                let gap = (0..3).map(|i| (f[i] - p[i]).powi(2)).sum::<f64>().sqrt();
                data.qpos_mut()[model.joint_qpos_address(slide)] = gap;
            }
        }
    }
    data.forward();
    let view = crate::sim::render_camera(renderer, &mut data, "camera", &RenderOptions::default())?;
    crate::sensor::canvas::Canvas::from_frame(&view.frame).png()
}

/// Re-runs candidate `candidate` of the frame of the scene in `scene_dir`
/// (its `scene.json`) with `config`, writing into `out`.
pub fn replay(scene_dir: &Path, candidate: usize, config: &EvalConfig, out: &Path) -> Result<()> {
    let scene_path = scene_dir.join("scene.json");
    let scene = Scene::from_file(&scene_path)?;
    let model = crate::sim::trial::trial_model(&scene.mjcf(), &config.trial)?;
    let view = scene.render_with(&model, 0)?;
    let candidates = detect(config, &scene.gripper, &view.noisy, scene.index as u64).candidates;
    let Some(c) = candidates.iter().find(|c| c.id == candidate) else {
        return Err(Error::input(
            &scene_path,
            format!(
                "its frame has no candidate {candidate} ({} candidates, ids 0..{})",
                candidates.len(),
                candidates.len()
            ),
        ));
    };
    let (grasp, target) = grasp_and_target(&scene, &view, &model, c);
    let mut runs = Vec::new();
    if config.engine != Engine::Rapier {
        let mut data = Data::new(&model)?;
        let (r, t) = run_trial_recorded(
            &mut data,
            &scene.gripper,
            &grasp,
            &target,
            &config.trial,
            Some(SAMPLE_S),
        )?;
        runs.push(("mujoco", r, t));
    }
    if config.engine != Engine::Mujoco {
        let (r, w) = crate::sim::rapier::run_trial_recorded(
            &scene.rapier_world(),
            &scene.gripper,
            &grasp,
            &target,
            &config.trial,
            Some(SAMPLE_S),
        )?;
        runs.push(("rapier", r, w.trajectory()));
    }
    let mut renderer = Renderer::new(&model)?;
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut summary = serde_json::Map::new();
    summary.insert("candidate".into(), candidate.into());
    summary.insert("target".into(), target.clone().into());
    summary.insert(
        "grasp".into(),
        serde_json::to_value(grasp).expect("grasps serialise"),
    );
    for (engine, result, trajectory) in &runs {
        files.push((
            format!("trajectory_{engine}.csv"),
            trajectory_csv(trajectory)?,
        ));
        let n = trajectory.samples.len();
        for k in 0..FRAMES.min(n) {
            let at = k * (n - 1) / (FRAMES - 1).max(1);
            let (time, poses) = &trajectory.samples[at];
            files.push((
                format!("{engine}_{k}_t{:04.0}ms.png", time * 1e3),
                render_sample(&model, &mut renderer, poses)?,
            ));
        }
        summary.insert(
            engine.to_string(),
            serde_json::to_value(result).expect("results serialise"),
        );
        crate::outln!(
            "{engine}: {} (target {target} rose {:.3} m)",
            result.outcome.as_str(),
            result.target_rise
        );
    }
    let json = crate::files::json_file(&summary);
    files.push(("replay.json".into(), json));
    let named: Vec<(&str, Vec<u8>)> = files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    for f in crate::files::write_files_atomically(out, &named)? {
        crate::outln!("  {}", f.display());
    }
    Ok(())
}
