//! The `edgegrasp` command line: parses arguments, calls the library, maps
//! errors to exit codes (0 ok, 2 bad input or usage, 3 environment failure).

use clap::{Parser, Subcommand};
use edgegrasp::sim::{self, mujoco};
use edgegrasp::{Error, Result};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "edgegrasp",
    version,
    about = "Simulation-in-the-loop evaluation of edge-based grasp detection"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a model camera (--mjcf, --camera) or a generated scene (--scene) to color.png,
    /// depth.png (uint16 mm), camera.json and segmentation.png (scenes also depth_clean.png).
    #[command(group(clap::ArgGroup::new("what").required(true).args(["mjcf", "scene"])))]
    Render {
        /// MJCF model file.
        #[arg(long, requires = "camera")]
        mjcf: Option<PathBuf>,
        /// Name of the camera in the model.
        #[arg(long)]
        camera: Option<String>,
        /// A scene.json from `edgegrasp scene`: rendered with its camera and sensor noise.
        #[arg(long, conflicts_with_all = ["mjcf", "camera", "width", "height", "hidden_groups"])]
        scene: Option<PathBuf>,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Image width in pixels (default: the model's visual/global offwidth).
        #[arg(long)]
        width: Option<u32>,
        /// Image height in pixels (default: the model's visual/global offheight).
        #[arg(long)]
        height: Option<u32>,
        /// Geom groups to hide from the camera, e.g. --hide 3 --hide 4.
        #[arg(long = "hide")]
        hidden_groups: Vec<usize>,
    },
    /// Generate scene N of a suite (scene.json, scene.xml), or a contact sheet of its first scenes.
    #[command(group(clap::ArgGroup::new("action").required(true).args(["index", "preview"])))]
    Scene {
        /// Scene suite (TOML), e.g. scenes/nightly.toml.
        #[arg(long)]
        suite: PathBuf,
        /// Scene index within the suite.
        #[arg(long, requires = "out")]
        index: Option<usize>,
        /// Output folder for scene.json and scene.xml.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write a contact sheet of the first --count scenes' colour images to this PNG.
        #[arg(long)]
        preview: Option<PathBuf>,
        /// How many scenes the contact sheet shows.
        #[arg(long, default_value_t = 8)]
        count: usize,
    },
    /// Detect grasp handles in one RGB-D frame: handles.json, timings.json, overlay.png.
    Detect(DetectArgs),
    /// Evaluate a suite: detect on every scene, label and execute every stage-1 hypothesis;
    /// writes candidates.csv and summary.json.
    Eval {
        /// Scene suite (TOML).
        #[arg(long)]
        suite: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Detector configuration (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Stage ablation from a run's candidates.csv: precision and success@1 per stage combination.
    Ablate {
        /// An eval output folder.
        #[arg(long)]
        run: PathBuf,
    },
    /// Cost-weight sweep over the (w1, w2, w3) simplex from a run's candidates.csv.
    Sweep {
        /// An eval output folder.
        #[arg(long)]
        run: PathBuf,
        /// Grid points along each edge of the simplex.
        #[arg(long, default_value_t = 11)]
        steps: usize,
    },
    /// Nightly regression gate: eval the nightly suite and compare with a baseline
    /// (exit 1 on a significant drop or a crashed scene).
    Nightly {
        /// Baseline summary (a summary.json).
        #[arg(long, default_value = "results/baseline.json")]
        baseline: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Suite to run.
        #[arg(long, default_value = "scenes/nightly.toml")]
        suite: PathBuf,
        /// Write this run's summary as the new baseline instead of comparing.
        #[arg(long)]
        write_baseline: bool,
    },
    /// Print the MuJoCo version and the off-screen GL backend this machine uses.
    Info,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["color", "pcd"])))]
struct DetectArgs {
    /// Colour image (PNG: RGB8; RGBA and grey accepted).
    #[arg(long, requires_all = ["depth", "camera"])]
    color: Option<PathBuf>,
    /// Depth image: 16-bit PNG (scaled by --depth-scale) or .npy (float32 m or uint16 mm).
    #[arg(long, requires = "color")]
    depth: Option<PathBuf>,
    /// Organized PCD (x y z + rgb/rgba), instead of --color/--depth.
    #[arg(long, conflicts_with_all = ["color", "depth"])]
    pcd: Option<PathBuf>,
    /// camera.json (fx fy cx cy width height); optional with --pcd (then fitted to the cloud).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Metres per depth-PNG unit (default: camera.json's depth_scale, else 0.001).
    #[arg(long)]
    depth_scale: Option<f64>,
    /// Detector configuration (TOML; missing fields take their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Gripper model (TOML; default: the built-in gripper_models/franka_hand.toml).
    #[arg(long)]
    gripper: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Also write the paper's Fig. 4 panels into this folder.
    #[arg(long)]
    debug: Option<PathBuf>,
}

fn nightly(
    baseline: &std::path::Path,
    out: &std::path::Path,
    suite: &std::path::Path,
    write: bool,
) -> Result<()> {
    use edgegrasp::eval::{nightly, run};
    let suite_def = edgegrasp::scene::Suite::from_file(suite)?;
    // Read the baseline first: a bad one should not cost a whole run.
    let base: Option<run::Summary> = if write {
        None
    } else {
        let text = std::fs::read_to_string(baseline)
            .map_err(|e| Error::input(baseline, format!("cannot read: {e}")))?;
        Some(
            serde_json::from_str(&text)
                .map_err(|e| Error::input(baseline, format!("not a summary: {e}")))?,
        )
    };
    let (summary, _) = run::evaluate(&suite_def, &run::EvalConfig::default(), out)?;
    let Some(base) = base else {
        let dir = baseline
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."));
        let name = baseline
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("baseline.json");
        let mut json = serde_json::to_vec_pretty(&summary).expect("summaries serialise");
        json.push(b'\n');
        edgegrasp::files::write_files_atomically(dir, &[(name, json)])?;
        println!(
            "wrote baseline {} ({} scenes, {} candidates)",
            baseline.display(),
            summary.scenes,
            summary.candidates
        );
        return Ok(());
    };
    let rows = nightly::compare(&base, &summary);
    let md = nightly::markdown(&rows, &summary.crashed);
    print!("{md}");
    edgegrasp::files::write_files_atomically(out, &[("comparison.md", md.into_bytes())])?;
    let regressed: Vec<&str> = rows
        .iter()
        .filter(|r| r.regressed)
        .map(|r| r.metric.as_str())
        .collect();
    if !regressed.is_empty() || !summary.crashed.is_empty() {
        return Err(Error::Regression(format!(
            "regression in {}{}",
            if regressed.is_empty() {
                "none of the metrics".to_string()
            } else {
                regressed.join(", ")
            },
            if summary.crashed.is_empty() {
                String::new()
            } else {
                format!("; {} scenes crashed", summary.crashed.len())
            }
        )));
    }
    println!("no significant regression against {}", baseline.display());
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render {
            mjcf,
            camera,
            scene,
            out,
            width,
            height,
            hidden_groups,
        } => {
            if let Some(path) = scene {
                let scene = edgegrasp::scene::Scene::from_file(&path)?;
                let files = scene.render()?.write(&out)?;
                println!(
                    "rendered scene {} of '{}' ({}):",
                    scene.index,
                    scene.suite,
                    mujoco::gl_backend()?
                );
                files.iter().for_each(|f| println!("  {}", f.display()));
                return Ok(());
            }
            let (Some(mjcf), Some(camera)) = (mjcf, camera) else {
                return Err(Error::Usage(
                    "render needs --mjcf and --camera, or --scene".into(),
                ));
            };
            let mut model = mujoco::Model::from_file(&mjcf)?;
            let (w0, h0) = model.offscreen_size();
            model.set_offscreen_size(width.unwrap_or(w0), height.unwrap_or(h0))?;
            let mut data = mujoco::Data::new(&model)?;
            let mut renderer = mujoco::Renderer::new(&model)?;
            let options = mujoco::RenderOptions {
                hidden_groups,
                ..Default::default()
            };
            let view = sim::render_camera(&mut renderer, &mut data, &camera, &options)?;
            let (w, h) = renderer.size();
            let files = sim::write_camera_view(&out, &view)?;
            println!(
                "rendered camera '{camera}' of {} at {w}x{h} ({}):",
                mjcf.display(),
                mujoco::gl_backend()?
            );
            for f in files {
                println!("  {}", f.display());
            }
            Ok(())
        }
        Command::Scene {
            suite,
            index,
            out,
            preview,
            count,
        } => scene(&suite, index, out, preview, count),
        Command::Detect(args) => detect(args),
        Command::Ablate { run } => ablate(&run),
        Command::Nightly {
            baseline,
            out,
            suite,
            write_baseline,
        } => nightly(&baseline, &out, &suite, write_baseline),
        Command::Sweep { run, steps } => sweep(&run, steps),
        Command::Eval {
            suite,
            out,
            config,
            jobs,
        } => {
            let suite_def = edgegrasp::scene::Suite::from_file(&suite)?;
            let mut eval = edgegrasp::eval::run::EvalConfig::default();
            if let Some(path) = config {
                eval.detector = edgegrasp::detector::DetectorConfig::from_file(&path)?;
            }
            if let Some(n) = jobs {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n.max(1))
                    .build_global()
                    .ok();
            }
            let t = std::time::Instant::now();
            let (summary, files) = edgegrasp::eval::run::evaluate(&suite_def, &eval, &out)?;
            let show = |r: &edgegrasp::eval::metrics::Rate| {
                format!(
                    "{:5.1} % [{:5.1}, {:5.1}] n={}",
                    100.0 * r.rate,
                    100.0 * r.lo,
                    100.0 * r.hi,
                    r.n
                )
            };
            println!(
                "{} scenes, {} candidates in {:.1} s",
                summary.scenes,
                summary.candidates,
                t.elapsed().as_secs_f64()
            );
            for (k, r) in &summary.precision {
                println!("precision {k:<7} {}", show(r));
            }
            for (k, r) in &summary.success {
                println!("success   {k:<7} {}", show(r));
            }
            println!("outcomes  {:?}", summary.outcomes);
            for c in &summary.crashed {
                eprintln!("edgegrasp: crashed: {c}");
            }
            files.iter().for_each(|f| println!("  {}", f.display()));
            if summary.crashed.is_empty() {
                Ok(())
            } else {
                Err(Error::MuJoCo(format!(
                    "{} scenes crashed",
                    summary.crashed.len()
                )))
            }
        }
        Command::Info => {
            mujoco::init()?;
            println!("edgegrasp {}", env!("CARGO_PKG_VERSION"));
            println!("MuJoCo {}", mujoco::version_string());
            println!("off-screen GL: {}", mujoco::gl_backend()?);
            Ok(())
        }
    }
}

fn scene(
    suite_path: &std::path::Path,
    index: Option<usize>,
    out: Option<PathBuf>,
    preview: Option<PathBuf>,
    count: usize,
) -> Result<()> {
    use edgegrasp::scene::{Suite, generate::generate, preview::contact_sheet};
    use edgegrasp::sensor::canvas::Canvas;
    let suite = Suite::from_file(suite_path)?;
    if let (Some(index), Some(out)) = (index, out) {
        let t = std::time::Instant::now();
        let scene = generate(&suite, index)?;
        let files = scene.write(&out)?;
        println!(
            "scene {index} of '{}': {} objects ({} removed), settled in {:.2} s simulated, {:.0} ms wall",
            suite.name,
            scene.objects.len(),
            scene.removed.len(),
            scene.settle.simulated_s,
            t.elapsed().as_secs_f64() * 1e3
        );
        files.iter().for_each(|f| println!("  {}", f.display()));
        return Ok(());
    }
    let Some(path) = preview else {
        return Err(Error::Usage(
            "scene needs --index and --out, or --preview".into(),
        ));
    };
    let count = count.min(suite.len());
    let mut images = Vec::new();
    for index in 0..count {
        let view = generate(&suite, index)?.render()?;
        eprint!("\rpreview: scene {}/{count}", index + 1);
        images.push((index, Canvas::from_frame(&view.noisy)));
    }
    eprintln!();
    let sheet = contact_sheet(&images, 4, 2);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("preview.png");
    edgegrasp::files::write_files_atomically(dir, &[(name, sheet.png()?)])?;
    println!(
        "contact sheet of {count} scenes of '{}': {}",
        suite.name,
        path.display()
    );
    Ok(())
}

fn default_weights() -> (edgegrasp::eval::experiments::Weights, f64) {
    let d = edgegrasp::detector::DetectorConfig::default();
    (
        edgegrasp::eval::experiments::Weights {
            w1: d.w1,
            w2: d.w2,
            w3: d.w3,
        },
        d.c_z_min_range,
    )
}

fn pct(r: &edgegrasp::eval::metrics::Rate) -> String {
    format!(
        "{:.1} % [{:.1}, {:.1}] (n = {})",
        100.0 * r.rate,
        100.0 * r.lo,
        100.0 * r.hi,
        r.n
    )
}

fn ablate(run: &std::path::Path) -> Result<()> {
    use edgegrasp::eval::experiments;
    let rows = experiments::read_candidates(&run.join("candidates.csv"))?;
    let (w, floor) = default_weights();
    let table = experiments::ablate(&rows, w, floor);
    let mut md = String::from("| stages | precision | success@1 |\n|---|---|---|\n");
    let mut csv = csv::Writer::from_writer(Vec::new());
    csv.write_record([
        "stages",
        "precision",
        "precision_lo",
        "precision_hi",
        "n",
        "success_at1",
        "success_lo",
        "success_hi",
        "frames",
    ])
    .map_err(|e| Error::Usage(e.to_string()))?;
    for r in &table {
        md.push_str(&format!(
            "| {} | {} | {} |\n",
            r.stages,
            pct(&r.precision),
            pct(&r.success_at1)
        ));
        let f = |v: f64| format!("{v:.6}");
        csv.write_record([
            r.stages.clone(),
            f(r.precision.rate),
            f(r.precision.lo),
            f(r.precision.hi),
            r.precision.n.to_string(),
            f(r.success_at1.rate),
            f(r.success_at1.lo),
            f(r.success_at1.hi),
            r.success_at1.n.to_string(),
        ])
        .map_err(|e| Error::Usage(e.to_string()))?;
    }
    let csv = csv.into_inner().map_err(|e| Error::Usage(e.to_string()))?;
    print!("{md}");
    edgegrasp::files::write_files_atomically(
        run,
        &[("ablation.csv", csv), ("ablation.md", md.into_bytes())],
    )?;
    Ok(())
}

fn sweep(run: &std::path::Path, steps: usize) -> Result<()> {
    use edgegrasp::eval::experiments;
    if !(2..=101).contains(&steps) {
        return Err(Error::Usage(format!(
            "--steps must be within 2..=101, got {steps}"
        )));
    }
    let rows = experiments::read_candidates(&run.join("candidates.csv"))?;
    let (w, floor) = default_weights();
    let points = experiments::sweep(&rows, steps, floor);
    let mut csv = csv::Writer::from_writer(Vec::new());
    for p in &points {
        csv.serialize((
            p.w1, p.w2, p.w3, p.at1.rate, p.at1.lo, p.at1.hi, p.at1.n, p.at5.rate, p.at5.lo,
            p.at5.hi, p.at5.n,
        ))
        .map_err(|e| Error::Usage(e.to_string()))?;
    }
    let body = csv.into_inner().map_err(|e| Error::Usage(e.to_string()))?;
    let mut file = b"w1,w2,w3,at1,at1_lo,at1_hi,at1_n,at5,at5_lo,at5_hi,at5_n\n".to_vec();
    file.extend(body);
    let png = experiments::sweep_heatmap(&points, steps).png()?;
    let files = edgegrasp::files::write_files_atomically(
        run,
        &[("sweep.csv", file), ("sweep.png", png)],
    )?;
    let best = experiments::best(&points).ok_or_else(|| Error::Usage("empty sweep".into()))?;
    let dist =
        ((best.w1 - w.w1).powi(2) + (best.w2 - w.w2).powi(2) + (best.w3 - w.w3).powi(2)).sqrt();
    println!(
        "best weights w1 = {:.2}, w2 = {:.2}, w3 = {:.2}: success@1 {}, success@5 {}; {:.2} from the default ({:.2}, {:.2}, {:.2})",
        best.w1,
        best.w2,
        best.w3,
        pct(&best.at1),
        pct(&best.at5),
        dist,
        w.w1,
        w.w2,
        w.w3
    );
    files.iter().for_each(|f| println!("  {}", f.display()));
    Ok(())
}

fn detect(args: DetectArgs) -> Result<()> {
    use edgegrasp::detector::{Detector, DetectorConfig, output, overlay};
    use edgegrasp::{files::write_files_atomically, sensor::read};
    let config = match &args.config {
        Some(path) => DetectorConfig::from_file(path)?,
        None => DetectorConfig::default(),
    };
    let hand = match &args.gripper {
        Some(path) => edgegrasp::gripper::GripperModel::from_file(path)?,
        None => edgegrasp::gripper::GripperModel::franka_hand(),
    };
    let frame = match (&args.pcd, &args.color, &args.depth) {
        (Some(pcd), _, _) => {
            let k = args.camera.as_deref().map(read::read_camera).transpose()?;
            let k = k.map(|c| edgegrasp::sensor::Intrinsics {
                fx: c.fx,
                fy: c.fy,
                cx: c.cx,
                cy: c.cy,
                width: c.width,
                height: c.height,
            });
            read::read_pcd(pcd, k)?
        }
        (None, Some(color), Some(depth)) => {
            let camera = args
                .camera
                .as_deref()
                .ok_or_else(|| Error::Usage("--camera is required with --color".into()))?;
            read::read_frame(color, depth, camera, args.depth_scale)?
        }
        _ => {
            return Err(Error::Usage(
                "give --color, --depth and --camera, or --pcd".into(),
            ));
        }
    };
    let detector = Detector::new(config, hand);
    let detection = detector.detect(&frame);
    let picture = overlay::overlay(&frame, &detection).png()?;
    let files = write_files_atomically(
        &args.out,
        &[
            ("handles.json", output::handles_json(&detection)),
            ("timings.json", output::timings_json(&detection)),
            ("overlay.png", picture),
        ],
    )?;
    if let Some(dir) = &args.debug {
        let panels: Vec<(&str, Vec<u8>)> = overlay::debug_panels(&frame, &detector, &detection)
            .into_iter()
            .map(|(name, canvas)| canvas.png().map(|png| (name, png)))
            .collect::<Result<_>>()?;
        write_files_atomically(dir, &panels)?;
    }
    let t = &detection.timings;
    println!(
        "{} valid handles of {} hypotheses on {} segments ({} valid points) in {:.1} ms",
        detection.handles().count(),
        detection.candidates.len(),
        detection.segmentation.segments.len(),
        detection.valid_points,
        t.total_ms
    );
    println!("rank   cost    a_b  a_axis   c_z(m)  width(m)  centre (m, camera)");
    for c in detection.handles().take(5) {
        let f = c.features.as_ref();
        let show = |v: Option<f64>| v.map_or("    -".to_string(), |v| format!("{v:5.3}"));
        println!(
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
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            let _ = e.print(); // --help, --version
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // clap's first line says what is wrong; the usage block is for --help.
            let text = e.to_string();
            let first = text
                .lines()
                .next()
                .unwrap_or("bad arguments")
                .trim_start_matches("error: ");
            eprintln!("edgegrasp: {first} (see --help)");
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("edgegrasp: {}", one_line(&e));
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

fn one_line(e: &Error) -> String {
    e.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}
