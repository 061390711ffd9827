//! One function per `edgegrasp` subcommand: what the binary calls once its
//! arguments are parsed. Each prints its own short report to stdout and
//! returns the library's error, which `main` maps to an exit code.

use crate::baselines::DetectorKind;
use crate::detector::{Detector, DetectorConfig, output, overlay};
use crate::error::{Error, Result};
use crate::eval::{run, rundir::RunDir};
use crate::files::write_files_atomically;
use crate::gripper::GripperModel;
use crate::scene::{Scene, Suite, generate::generate, preview::contact_sheet};
use crate::sensor::{Intrinsics, canvas::Canvas, read};
use crate::sim::{self, mujoco};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

pub use crate::eval::experiments::{run_ablate as ablate, run_sweep as sweep};
pub use crate::eval::nightly::{ClearSection, run_nightly as nightly};

fn print_files(files: &[PathBuf]) {
    files
        .iter()
        .for_each(|f| crate::outln!("  {}", f.display()));
}

/// `render --scene`: a generated scene with its camera and sensor noise.
pub fn render_scene(scene: &Path, out: &Path) -> Result<()> {
    let scene = Scene::from_file(scene)?;
    let files = scene.render()?.write(out)?;
    crate::outln!(
        "rendered scene {} of '{}' ({}):",
        scene.index,
        scene.suite,
        mujoco::gl_backend()?
    );
    print_files(&files);
    Ok(())
}

/// `render --mjcf --camera`: one camera of a model.
pub fn render_model(
    mjcf: &Path,
    camera: &str,
    out: &Path,
    size: (Option<u32>, Option<u32>),
    hidden_groups: Vec<usize>,
) -> Result<()> {
    let mut model = mujoco::Model::from_file(mjcf)?;
    let (w0, h0) = model.offscreen_size();
    model.set_offscreen_size(size.0.unwrap_or(w0), size.1.unwrap_or(h0))?;
    let mut data = mujoco::Data::new(&model)?;
    let mut renderer = mujoco::Renderer::new(&model)?;
    let options = mujoco::RenderOptions {
        hidden_groups,
        ..Default::default()
    };
    let view =
        sim::render_camera(&mut renderer, &mut data, camera, &options).map_err(|e| match e {
            Error::Usage(m) => Error::input(mjcf, m),
            other => other,
        })?;
    let (w, h) = renderer.size();
    let files = sim::write_camera_view(out, &view)?;
    crate::outln!(
        "rendered camera '{camera}' of {} at {w}x{h} ({}):",
        mjcf.display(),
        mujoco::gl_backend()?
    );
    print_files(&files);
    Ok(())
}

/// `scene --index --out`: scene N of a suite as scene.json and scene.xml.
pub fn scene(suite_path: &Path, index: usize, out: &Path) -> Result<()> {
    let suite = Suite::from_file(suite_path)?;
    if index >= suite.len() {
        return Err(Error::input(
            suite_path,
            format!("--index {index}: the suite has {} scenes", suite.len()),
        ));
    }
    let t = std::time::Instant::now();
    let scene = generate(&suite, index)?;
    let files = scene.write(out)?;
    crate::outln!(
        "scene {index} of '{}': {} objects ({} removed), settled in {:.2} s simulated, {:.0} ms wall",
        suite.name,
        scene.objects.len(),
        scene.removed.len(),
        scene.settle.simulated_s,
        t.elapsed().as_secs_f64() * 1e3
    );
    print_files(&files);
    Ok(())
}

/// `scene --preview`: a contact sheet of the first `count` scenes.
pub fn preview(suite_path: &Path, path: &Path, count: usize) -> Result<()> {
    let suite = Suite::from_file(suite_path)?;
    let (dir, name) = crate::files::dir_and_name(path)?;
    let count = count.min(suite.len());
    let mut images = Vec::new();
    for index in 0..count {
        let view = generate(&suite, index)?.render()?;
        eprint!("\rpreview: scene {}/{count}", index + 1);
        images.push((index, Canvas::from_frame(&view.noisy)));
    }
    eprintln!();
    let sheet = contact_sheet(&images, 4, 2);
    write_files_atomically(dir, &[(name, sheet.png()?)])?;
    crate::outln!(
        "contact sheet of {count} scenes of '{}': {}",
        suite.name,
        path.display()
    );
    Ok(())
}

/// Where `detect` reads its frame from.
pub enum FrameSource {
    /// Colour + depth (PNG or .npy) + camera.json; an optional depth scale.
    Images {
        color: PathBuf,
        depth: PathBuf,
        camera: PathBuf,
        depth_scale: Option<f64>,
    },
    /// An organized PCD, with optional camera.json (else fitted to the cloud).
    Pcd {
        pcd: PathBuf,
        camera: Option<PathBuf>,
    },
}

/// `detect`: handles.json, timings.json and overlay.png (and the Fig. 4
/// panels into `debug`) for one frame.
pub fn detect(
    source: &FrameSource,
    kind: DetectorKind,
    config: Option<&Path>,
    gripper: Option<&Path>,
    out: &Path,
    debug: Option<&Path>,
    threads: usize,
) -> Result<()> {
    let hand = gripper.map_or_else(|| Ok(GripperModel::franka_hand()), GripperModel::from_file)?;
    let frame = match source {
        FrameSource::Pcd { pcd, camera } => {
            let k = camera.as_deref().map(read::read_camera).transpose()?;
            read::read_pcd(pcd, k.as_ref().map(Intrinsics::from))?
        }
        FrameSource::Images {
            color,
            depth,
            camera,
            depth_scale,
        } => read::read_frame(color, depth, camera, *depth_scale)?,
    };
    if kind == DetectorKind::PasPlatt {
        if debug.is_some() {
            return Err(Error::Usage(
                "--debug draws the edge detector's Fig. 4 panels; pas_platt has none".into(),
            ));
        }
        return detect_pas_platt(&frame, config, hand, out);
    }
    let config = config.map_or_else(|| Ok(DetectorConfig::default()), DetectorConfig::from_file)?;
    let detector = Detector::new(config, hand).with_threads(threads);
    let detection = detector.detect(&frame);
    let picture = overlay::overlay(&frame, &detection).png()?;
    let files = write_files_atomically(
        out,
        &[
            ("handles.json", output::handles_json(&detection)),
            ("timings.json", output::timings_json(&detection)),
            ("overlay.png", picture),
        ],
    )?;
    if let Some(dir) = debug {
        let panels: Vec<(&str, Vec<u8>)> = overlay::debug_panels(&frame, &detector, &detection)
            .into_iter()
            .map(|(name, canvas)| canvas.png().map(|png| (name, png)))
            .collect::<Result<_>>()?;
        write_files_atomically(dir, &panels)?;
    }
    crate::outln!(
        "{} valid handles of {} hypotheses on {} segments ({} valid points) in {:.1} ms",
        detection.handles().count(),
        detection.candidates.len(),
        detection.segmentation.segments.len(),
        detection.valid_points,
        detection.timings.total_ms
    );
    crate::outln!("rank   cost    a_b  a_axis   c_z(m)  width(m)  centre (m, camera)");
    let show = |v: Option<f64>| v.map_or("    -".to_string(), |v| format!("{v:5.3}"));
    for c in detection.handles().take(5) {
        let f = c.features.as_ref();
        crate::outln!(
            "{:>4}  {}  {}  {}  {}    {:.3}  ({:.3}, {:.3}, {:.3})",
            c.rank.unwrap_or(0),
            show(c.cost),
            show(f.map(|f| f.a_b)),
            show(f.map(|f| f.a_axis)),
            show(f.map(|f| f.c_z)),
            c.width,
            c.center[0],
            c.center[1],
            c.center[2]
        );
    }
    print_files(&files);
    Ok(())
}

/// `detect --detector pas_platt`: the baseline's handles.json and an overlay
/// of its top five handles' closing axes.
fn detect_pas_platt(
    frame: &crate::sensor::Frame,
    config: Option<&Path>,
    hand: GripperModel,
    out: &Path,
) -> Result<()> {
    use crate::baselines::pas_platt::{PasPlatt, PasPlattConfig};
    let config = config.map_or_else(|| Ok(PasPlattConfig::default()), PasPlattConfig::from_file)?;
    let detection = PasPlatt::new(config, hand).detect(frame);
    let canvas = crate::baselines::pas_platt::overlay(frame, &detection);
    let handles = serde_json::to_vec_pretty(&detection.candidates).expect("candidates serialise");
    let files = write_files_atomically(
        out,
        &[("handles.json", handles), ("overlay.png", canvas.png()?)],
    )?;
    let stage = |s: u8| detection.candidates.iter().filter(|c| c.stage >= s).count();
    crate::outln!(
        "pas_platt: {} hypotheses, {} antipodal, {} handles in {:.1} ms",
        stage(1),
        stage(2),
        stage(3),
        detection.total_ms
    );
    print_files(&files);
    Ok(())
}

/// The most worker threads `--jobs` may ask for: four per hardware thread.
pub fn max_jobs() -> usize {
    4 * std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `eval`: every scene of a suite, into one consistent run folder.
pub fn eval(
    suite_path: &Path,
    out: &Path,
    detector: &DetectorChoice,
    jobs: Option<usize>,
    options: EvalOptions,
) -> Result<()> {
    use crate::eval::checkpoint::{Checkpoint, RunKey};
    let EvalOptions {
        engine,
        shard,
        resume,
        timestep,
    } = options;
    let timestep = trial_timestep(timestep, engine)?;
    let (suite, mut eval, pool) = run_setup(suite_path, detector, jobs)?;
    eval.engine = engine;
    eval.trial.timestep = timestep;
    let mut dir = RunDir::begin(out)?;
    let key = RunKey {
        suite_sha256: suite.sha256.clone(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        config_sha256: crate::files::sha256_hex(
            &serde_json::to_vec(&eval).expect("configurations serialise"),
        ),
        shard,
    };
    let (checkpoint, done) = Checkpoint::open(dir.checkpoint_dir(), &key, resume)?;
    if resume {
        let total = (0..suite.len())
            .filter(|&i| shard.is_none_or(|s| s.holds(i)))
            .count();
        crate::outln!(
            "resuming: {} of {total} scenes finished before, running {}",
            done.len(),
            total - done.len()
        );
    }
    let t = std::time::Instant::now();
    let evaluation =
        pool.install(|| run::evaluate_resumable(&suite, &eval, shard, Some(&checkpoint), done))?;
    for (name, bytes) in &evaluation.files {
        dir.write(name, bytes)?;
    }
    let files = dir.publish()?;
    checkpoint.finish();
    let summary = &evaluation.summary;
    crate::outln!(
        "{} scenes, {} candidates in {:.1} s",
        summary.scenes,
        summary.candidates,
        t.elapsed().as_secs_f64()
    );
    for (k, r) in &summary.precision {
        crate::outln!("precision {k:<7} {r}");
    }
    for (k, r) in &summary.success {
        crate::outln!("success   {k:<7} {r}");
    }
    crate::outln!("outcomes  {:?}", summary.outcomes);
    if let Some(e) = &summary.engines {
        crate::outln!(
            "engines   MuJoCo {}, rapier3d {}, agreement {}, kappa {}",
            e.mujoco,
            e.rapier,
            e.agreement,
            e.kappa.map_or("-".into(), |k| format!("{k:.3}"))
        );
    }
    if !summary.detector_errors.is_empty() {
        crate::outln!(
            "detector  {} frames without an answer (first: scene {}: {})",
            summary.detector_errors.len(),
            summary.detector_errors[0].scene,
            summary.detector_errors[0].reason
        );
    }
    print_files(&files);
    external_stopped(&eval)?;
    crashes(&summary.crashed)
}

/// `export`: every scene's noisy frame, the detector's inputs and nothing
/// else, for a detector that runs elsewhere: `frame_N/` (`color.png`,
/// `depth.png` uint16 mm, `depth.npy` float32 m, `camera.json`) and
/// `requests.jsonl`, the protocol's request for each frame with paths
/// relative to `out`. `eval --grasps` takes the replies back.
pub fn export(suite_path: &Path, out: &Path, jobs: Option<usize>) -> Result<()> {
    use rayon::prelude::*;
    let (suite, _, pool) = run_setup(suite_path, &DetectorChoice::default(), jobs)?;
    let dir = std::sync::Mutex::new(RunDir::begin(out)?);
    let t = std::time::Instant::now();
    let bar = run::progress_bar(suite.len(), "scenes", format!("export {}", suite.name));
    let requests: Vec<Result<String>> = pool.install(|| {
        (0..suite.len())
            .into_par_iter()
            .map(|index| {
                let scene = generate(&suite, index)?;
                let view = scene.render()?;
                let folder = format!("frame_{index}");
                let files = crate::sensor::frame::frame_files(&view.noisy)?;
                {
                    let mut dir = dir.lock().expect("no panics hold the lock");
                    for (name, bytes) in &files {
                        dir.write(&format!("{folder}/{name}"), bytes)?;
                    }
                }
                bar.inc(1);
                Ok(crate::external::offline::request_line(
                    index as u64,
                    Path::new(&folder),
                    (&scene.gripper).into(),
                ))
            })
            .collect()
    });
    bar.finish_and_clear();
    let requests = requests.into_iter().collect::<Result<Vec<String>>>()?;
    let mut dir = dir.into_inner().expect("no panics hold the lock");
    dir.write("requests.jsonl", requests.concat().as_bytes())?;
    dir.publish()?;
    crate::outln!(
        "exported {} frames of '{}' in {:.1} s into {}: frame_N/ and requests.jsonl",
        suite.len(),
        suite.name,
        t.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// `stability`: the suite under `seeds` suite seeds; stability.md, .json, .png in `out`.
pub fn stability(
    suite_path: &Path,
    out: &Path,
    detector: &DetectorChoice,
    jobs: Option<usize>,
    seeds: usize,
) -> Result<()> {
    use crate::eval::stability::{markdown, stability};
    if !(2..=100).contains(&seeds) {
        return Err(Error::Usage(format!(
            "--seeds must be within 2..=100 (a spread needs two), got {seeds}"
        )));
    }
    let (suite, eval, pool) = run_setup(suite_path, detector, jobs)?;
    let t = std::time::Instant::now();
    let s = pool.install(|| {
        stability(&suite, &eval, seeds, |seed, summary| {
            crate::outln!(
                "seed {seed}: success@1 {}, precision stage3 {} ({:.0} s)",
                summary.success["at1"],
                summary.precision["stage3"],
                t.elapsed().as_secs_f64()
            );
        })
    })?;
    let md = markdown(&s);
    let json = crate::files::json_file(&s);
    let files = write_files_atomically(
        out,
        &[
            ("stability.md", md.clone().into_bytes()),
            ("stability.json", json),
            ("stability.png", crate::eval::plots::stability_plot(&s)?),
        ],
    )?;
    crate::outln!("{md}");
    print_files(&files);
    Ok(())
}

/// `merge`: shard run folders into one run folder.
pub fn merge(shards: &[std::path::PathBuf], out: &Path) -> Result<()> {
    let t = std::time::Instant::now();
    let merged = crate::eval::merge::merge(shards)?;
    let mut dir = RunDir::begin(out)?;
    for (name, bytes) in &merged.files {
        dir.write(name, bytes)?;
    }
    let files = dir.publish()?;
    crate::outln!(
        "{} in {:.2} s",
        merged.description,
        t.elapsed().as_secs_f64()
    );
    print_files(&files);
    Ok(())
}

/// `replay`: one hypothesis of a scene's frame re-run in one engine or both.
pub fn replay(
    scene: &Path,
    candidate: usize,
    engine: crate::eval::engines::Engine,
    kind: DetectorKind,
    config: Option<&Path>,
    timestep: f64,
    out: &Path,
) -> Result<()> {
    let timestep = trial_timestep(timestep, engine)?;
    if kind == DetectorKind::External {
        return Err(Error::Usage(
            "replay runs the built-in detectors (edge, pas_platt); it cannot replay an external detector's grasps yet".into(),
        ));
    }
    let mut eval = detector_config(kind, config, &ExternalOptions::default())?;
    eval.engine = engine;
    eval.trial.timestep = timestep;
    crate::eval::replay::replay(scene, candidate, &eval, out)
}

/// An external detector as the command line names it.
#[derive(Clone, Debug, Default)]
pub struct ExternalOptions {
    /// `--detector-cmd`: run through the protocol.
    pub command: Option<String>,
    /// `--grasps`: grasps computed offline (`eval` only).
    pub grasps: Option<PathBuf>,
    /// `--detector-name`.
    pub name: String,
    /// `--detector-timeout` (s).
    pub timeout_s: f64,
}

/// The run's configuration for `kind`, its detector's read from `config`;
/// `--detector-cmd` or `--grasps` make it an external detector's.
pub fn detector_config(
    kind: DetectorKind,
    config: Option<&Path>,
    external: &ExternalOptions,
) -> Result<run::EvalConfig> {
    let is_external = external.command.is_some() || external.grasps.is_some();
    let kind = if is_external {
        DetectorKind::External
    } else {
        kind
    };
    let mut eval = run::EvalConfig {
        method: kind,
        ..Default::default()
    };
    match (kind, config) {
        (DetectorKind::Edge, Some(path)) => eval.detector = DetectorConfig::from_file(path)?,
        (DetectorKind::PasPlatt, Some(path)) => {
            eval.pas_platt = crate::baselines::pas_platt::PasPlattConfig::from_file(path)?
        }
        (DetectorKind::External, Some(_)) => {
            return Err(Error::Usage(
                "--config configures the built-in detectors; an external one takes its own settings in --detector-cmd".into(),
            ));
        }
        (_, None) => {}
    }
    if kind == DetectorKind::External {
        eval.external = Some(external_detector(external)?);
    }
    Ok(eval)
}

/// The external detector of the command line, checked.
fn external_detector(o: &ExternalOptions) -> Result<crate::external::External> {
    use crate::external::{External, offline::GraspFile};
    let name_ok = !o.name.is_empty()
        && o.name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
    if !name_ok {
        return Err(Error::Usage(format!(
            "--detector-name must be letters, digits, '_', '-' or '.', got '{}'",
            o.name
        )));
    }
    match (&o.command, &o.grasps) {
        (Some(command), None) => {
            if command.trim().is_empty() {
                return Err(Error::Usage("--detector-cmd is empty".into()));
            }
            if !(o.timeout_s.is_finite() && o.timeout_s > 0.0) {
                return Err(Error::Usage(format!(
                    "--detector-timeout must be a positive number of seconds, got {}",
                    o.timeout_s
                )));
            }
            Ok(External::command(&o.name, command, o.timeout_s))
        }
        (None, Some(path)) => Ok(External::file(&o.name, GraspFile::read(path)?)),
        (Some(_), Some(_)) => Err(Error::Usage(
            "give --detector-cmd or --grasps, not both".into(),
        )),
        (None, None) => Err(Error::Usage(
            "--detector external needs --detector-cmd (or, with eval, --grasps FILE)".into(),
        )),
    }
}

/// After a run has written its files: exit 3 when its external detector
/// stopped (it exited twice).
fn external_stopped(eval: &run::EvalConfig) -> Result<()> {
    match eval.external.as_ref().and_then(|e| e.stopped()) {
        Some(why) => Err(Error::External(format!(
            "{why}; the frames after it are recorded as errors"
        ))),
        None => Ok(()),
    }
}

/// Which detector a run runs, as the command line says.
#[derive(Default)]
pub struct DetectorChoice {
    pub kind: DetectorKind,
    /// A built-in detector's configuration file.
    pub config: Option<PathBuf>,
    pub external: ExternalOptions,
}

/// What `eval` takes beyond a run over a suite.
pub struct EvalOptions {
    /// The engine(s) of the trials.
    pub engine: crate::eval::engines::Engine,
    /// Only this shard's scenes.
    pub shard: Option<run::Shard>,
    /// Resume a killed run into the same folder.
    pub resume: bool,
    /// MuJoCo's time step in the trials (s).
    pub timestep: f64,
}

/// `--timestep`, checked: a positive number of seconds up to
/// `MAX_TIMESTEP`, and MuJoCo's (rapier3d steps its own 2 ms).
fn trial_timestep(timestep: f64, engine: crate::eval::engines::Engine) -> Result<f64> {
    use crate::sim::trial::{DEFAULT_TIMESTEP, MAX_TIMESTEP};
    if !(timestep.is_finite() && timestep > 0.0 && timestep <= MAX_TIMESTEP) {
        return Err(Error::Usage(format!(
            "--timestep must be a time step in seconds, above 0 and at most {MAX_TIMESTEP}, got {timestep}"
        )));
    }
    if engine == crate::eval::engines::Engine::Rapier && timestep != DEFAULT_TIMESTEP {
        return Err(Error::Usage(
            "--timestep sets MuJoCo's trials; --engine rapier steps its own 2 ms".into(),
        ));
    }
    Ok(timestep)
}

/// The suite, the run's configuration and the worker pool of `eval` and `clear`.
fn run_setup(
    suite_path: &Path,
    detector: &DetectorChoice,
    jobs: Option<usize>,
) -> Result<(Suite, run::EvalConfig, Workers)> {
    if let Some(n) = jobs
        && !(1..=max_jobs()).contains(&n)
    {
        return Err(Error::Usage(format!(
            "--jobs must be within 1..={} (4 per hardware thread), got {n}",
            max_jobs()
        )));
    }
    let suite = Suite::from_file(suite_path)?;
    let eval = detector_config(
        detector.kind,
        detector.config.as_deref(),
        &detector.external,
    )?;
    let pool = Workers::new(jobs.unwrap_or(0))?;
    Ok((suite, eval, pool))
}

/// A rayon pool whose threads are joined when it is dropped.
///
/// Dropping a plain `rayon::ThreadPool` only asks its threads to stop: they
/// then exit, freeing their per-thread heap caches and running EGL's and
/// Mesa's per-thread destructors, while the main thread may already be in
/// `exit()` running the libraries' destructors (Mesa's among them) over the
/// same heap: a double free that aborted a CI run. Joining first orders the
/// two.
struct Workers {
    pool: Option<rayon::ThreadPool>,
    threads: Arc<Mutex<Vec<std::thread::JoinHandle<()>>>>,
}

impl Workers {
    /// `n` threads; 0 for one per hardware thread.
    fn new(n: usize) -> Result<Workers> {
        let threads = Arc::new(Mutex::new(Vec::new()));
        let spawned = Arc::clone(&threads);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .spawn_handler(move |thread| {
                let handle = std::thread::Builder::new()
                    .name(format!("edgegrasp-worker-{}", thread.index()))
                    .spawn(|| thread.run())?;
                spawned
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(handle);
                Ok(())
            })
            .build()
            .map_err(|e| Error::Usage(format!("--jobs: {e}")))?;
        Ok(Workers {
            pool: Some(pool),
            threads,
        })
    }

    fn install<R: Send>(&self, job: impl FnOnce() -> R + Send) -> R {
        self.pool
            .as_ref()
            .expect("the pool lives until drop")
            .install(job)
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        drop(self.pool.take());
        let threads = std::mem::take(&mut *self.threads.lock().unwrap_or_else(|e| e.into_inner()));
        for thread in threads {
            // A worker that panicked has already reported it through rayon.
            let _ = thread.join();
        }
    }
}

/// Crashed scenes or rounds, printed; an error (exit 1) when there are any.
fn crashes(crashed: &[crate::eval::summary::Crash]) -> Result<()> {
    for c in crashed {
        eprintln!("edgegrasp: crashed: {c}");
    }
    match crashed.first() {
        None => Ok(()),
        Some(c) => Err(Error::MuJoCo(format!(
            "{} scenes crashed (first: {c})",
            crashed.len()
        ))),
    }
}

/// `clear`: the clutter-removal protocol over every scene of a suite (or of a shard).
pub fn clear(
    suite_path: &Path,
    out: &Path,
    detector: &DetectorChoice,
    jobs: Option<usize>,
    shard: Option<run::Shard>,
) -> Result<()> {
    let (suite, eval, pool) = run_setup(suite_path, detector, jobs)?;
    let mut dir = RunDir::begin(out)?;
    let rules = crate::eval::clear::ClearRules::default();
    let t = std::time::Instant::now();
    let clearing = pool.install(|| crate::eval::clear::clear(&suite, &eval, &rules, shard))?;
    for (name, bytes) in &clearing.files {
        dir.write(name, bytes)?;
    }
    let files = dir.publish()?;
    let s = &clearing.summary;
    crate::outln!(
        "{} rounds, {} attempts in {:.1} s\nGSR {}\nDR  {}\nended {:?}",
        s.rounds,
        s.attempts,
        t.elapsed().as_secs_f64(),
        s.gsr,
        s.dr,
        s.ended
    );
    print_files(&files);
    external_stopped(&eval)?;
    crashes(&s.crashed)
}

/// `info`: versions and the off-screen GL backend.
pub fn info() -> Result<()> {
    mujoco::init()?;
    crate::outln!("edgegrasp {}", env!("CARGO_PKG_VERSION"));
    crate::outln!("MuJoCo {}", mujoco::version_string());
    crate::outln!("off-screen GL: {}", mujoco::gl_backend()?);
    Ok(())
}

/// `compare`: two runs of one suite as the paper's Table 2 (compare.md, compare.json, compare.png).
pub fn compare(a: &Path, b: &Path, out: &Path) -> Result<()> {
    use crate::eval::compare::{compare_runs, markdown};
    use crate::eval::nightly::read_baseline;
    let (sa, sb) = (
        read_baseline(&a.join("summary.json"))?,
        read_baseline(&b.join("summary.json"))?,
    );
    let rows = compare_runs(&sa, &sb).map_err(|m| Error::input(b.join("summary.json"), m))?;
    let md = markdown(&sa, &sb, &rows);
    let json = crate::files::json_file(&rows);
    let files = write_files_atomically(
        out,
        &[
            ("compare.md", md.clone().into_bytes()),
            ("compare.json", json),
            (
                "compare.png",
                crate::eval::plots::compare_plot(&rows, sa.detector_label(), sb.detector_label())?,
            ),
        ],
    )?;
    crate::outln!("{md}");
    print_files(&files);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::Workers;
    use std::sync::atomic::{AtomicUsize, Ordering};

    static EXITED: AtomicUsize = AtomicUsize::new(0);

    /// Counts, when its thread exits, that the thread's destructors have run.
    struct OnExit;
    impl Drop for OnExit {
        fn drop(&mut self) {
            EXITED.fetch_add(1, Ordering::SeqCst);
        }
    }
    thread_local! {
        static GUARD: OnExit = const { OnExit };
    }

    #[test]
    fn dropping_the_workers_waits_for_their_threads_to_exit() {
        let workers = Workers::new(3).unwrap();
        workers.install(|| rayon::broadcast(|_| GUARD.with(|_| ())));
        assert_eq!(EXITED.load(Ordering::SeqCst), 0);
        drop(workers);
        // Every thread's destructors ran before drop returned.
        assert_eq!(EXITED.load(Ordering::SeqCst), 3);
    }
}
