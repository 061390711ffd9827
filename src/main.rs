//! The `edgegrasp` command line: parses arguments, calls one library function
//! per subcommand (`edgegrasp::commands`), maps errors to exit codes: 0 ok,
//! 1 regression (nightly), 2 bad input or usage, 3 environment or output failure.

use clap::{Args, Parser, Subcommand};
use edgegrasp::{Error, Result, commands};
use std::path::PathBuf;
use std::process::ExitCode;

/// mimalloc, not glibc's malloc: glibc unmaps a freed buffer of a few MB and
/// the next one faults in page by page; mimalloc reuses its segments (a
/// 640x480 detection: 9.9k page faults down to 0.4k, the normals 50 -> 42 ms).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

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

/// `eval`: a run over a suite, and the engine that executes its trials.
#[derive(Args)]
struct EvalArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Physics engine of the trials: MuJoCo, rapier3d, or both (then
    /// candidates.csv gains outcome_rapier and the report their agreement).
    #[arg(long, value_enum, default_value = "mujoco")]
    engine: edgegrasp::eval::engines::Engine,
    /// Evaluate only shard K of N (scenes with index = K mod N), as K/N; auto/N takes K
    /// from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX. `merge` puts shards together.
    #[arg(long, value_parser = edgegrasp::eval::run::Shard::parse)]
    shard: Option<edgegrasp::eval::run::Shard>,
    /// After a killed run into the same --out: run only the scenes it had not
    /// finished (kept in .OUT.checkpoint beside it) and write the same files.
    #[arg(long)]
    resume: bool,
    /// Grasps an external detector computed offline on `export`'s frames: one
    /// reply of the protocol a line (implies --detector external).
    #[arg(long, conflicts_with = "detector_cmd")]
    grasps: Option<PathBuf>,
    /// MuJoCo's time step in the trials (s). Outcomes move with it (README,
    /// "Benchmarks"): `compare` a run at 0.001 with one at the default to
    /// see how far a result is from converged.
    #[arg(long, default_value_t = edgegrasp::sim::trial::DEFAULT_TIMESTEP)]
    timestep: f64,
}

/// `clear`: a run over a suite's rounds.
#[derive(Args)]
struct ClearArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Play only shard K of N (rounds with index = K mod N), as K/N or auto/N (as eval's).
    #[arg(long, value_parser = edgegrasp::eval::run::Shard::parse)]
    shard: Option<edgegrasp::eval::run::Shard>,
}

/// What a run over a suite takes (`eval`, `clear`).
#[derive(Args)]
struct RunArgs {
    /// Scene suite (TOML).
    #[arg(long)]
    suite: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Which detector: the paper's edge-based handles, or the Pas & Platt baseline.
    #[arg(long, value_enum, default_value = "edge")]
    detector: edgegrasp::baselines::DetectorKind,
    /// Configuration of that detector (TOML).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    external: ExternalArgs,
    /// Worker threads, 1 to 4 per hardware thread (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

/// A detector of your own (README, "Bring your own detector").
#[derive(Args)]
struct ExternalArgs {
    /// An external detector's command line, run by `sh -c` once per worker; it
    /// answers the JSON-lines protocol on stdin/stdout (implies --detector external).
    #[arg(long)]
    detector_cmd: Option<String>,
    /// The name an external detector's rows and summary carry.
    #[arg(long, default_value = "external")]
    detector_name: String,
    /// Seconds an external detector's reply may take; a later one is that frame's error.
    #[arg(long, default_value_t = 60.0)]
    detector_timeout: f64,
}

impl ExternalArgs {
    fn options(&self, grasps: Option<PathBuf>) -> commands::ExternalOptions {
        commands::ExternalOptions {
            command: self.detector_cmd.clone(),
            grasps,
            name: self.detector_name.clone(),
            timeout_s: self.detector_timeout,
        }
    }
}

impl RunArgs {
    /// The detector of the run (`grasps`: eval's offline grasps file).
    fn detector(&self, grasps: Option<PathBuf>) -> commands::DetectorChoice {
        commands::DetectorChoice {
            kind: self.detector,
            config: self.config.clone(),
            external: self.external.options(grasps),
        }
    }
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
    /// writes one run folder: candidates.csv, summary.json, report.md, plots/, scenes/, manifest.json.
    Eval(EvalArgs),
    /// Every scene's noisy frame and camera (a detector's inputs) for a detector that runs
    /// elsewhere: frame_N/ and requests.jsonl; `eval --grasps` evaluates its replies.
    Export {
        /// Scene suite (TOML).
        #[arg(long)]
        suite: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads, 1 to 4 per hardware thread (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Clutter removal (VGN's protocol): each scene a round of grasps on a world that
    /// carries over; writes rounds.csv, summary.json (GSR, DR), report.md, rounds/, manifest.json.
    Clear(ClearArgs),
    /// Put the shards of one run (eval --shard K/N) together into the run folder a
    /// single eval would have written.
    Merge {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// The shard run folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
    /// Re-run one hypothesis of a scene's frame in one engine or both: trajectories
    /// (CSV), five rendered frames per engine and replay.json.
    Replay {
        /// A folder with the scene's scene.json (`edgegrasp scene --suite S --index N --out DIR`).
        #[arg(long)]
        scene: PathBuf,
        /// The candidate id (candidates.csv's `candidate`).
        #[arg(long)]
        candidate: usize,
        #[arg(long, value_enum, default_value = "both")]
        engine: edgegrasp::eval::engines::Engine,
        #[arg(long, value_enum, default_value = "edge")]
        detector: edgegrasp::baselines::DetectorKind,
        /// Configuration of that detector (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// MuJoCo's time step in the trials (s): the run's `--timestep`.
        #[arg(long, default_value_t = edgegrasp::sim::trial::DEFAULT_TIMESTEP)]
        timestep: f64,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Stage ablation from a run's candidates.csv: precision and success@1 per stage combination.
    Ablate {
        /// An eval output folder.
        #[arg(long)]
        run: PathBuf,
    },
    /// Two runs of one suite side by side (the paper's Table 2: e.g. edge vs pas_platt):
    /// compare.md and compare.json.
    Compare {
        /// Two eval output folders: A and B.
        #[arg(long, num_args = 2, required = true)]
        runs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Seed stability: the suite under K suite seeds (new scenes of the same mix), each
    /// metric's spread across seeds beside its Wilson interval: stability.md, .json, .png.
    Stability {
        #[command(flatten)]
        run: RunArgs,
        /// How many suite seeds: the suite's own, then seed + 1, ...
        #[arg(long, default_value_t = 5)]
        seeds: usize,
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
        #[arg(long, required_unless_present = "from_run")]
        out: Option<PathBuf>,
        /// Gate this finished run of the suite (a merged one, say) instead of running it;
        /// comparison.md is added to it.
        #[arg(long, conflicts_with_all = ["out", "write_baseline", "clear"])]
        from_run: Option<PathBuf>,
        /// Suite to run.
        #[arg(long, default_value = "scenes/nightly.toml")]
        suite: PathBuf,
        /// Write this run's summary as the new baseline instead of comparing.
        #[arg(long)]
        write_baseline: bool,
        /// Which detector the gate runs (the baseline must be of the same one).
        #[arg(long, value_enum, default_value = "edge")]
        detector: edgegrasp::baselines::DetectorKind,
        #[command(flatten)]
        external: ExternalArgs,
        /// Also play this clutter-removal suite and gate its GSR and DR.
        #[arg(long)]
        clear: Option<PathBuf>,
        /// The clutter-removal baseline (a `clear` run's summary.json).
        #[arg(
            long,
            default_value = "results/baseline_clear.json",
            requires = "clear"
        )]
        clear_baseline: PathBuf,
    },
    /// Print the MuJoCo version and the off-screen GL backend this machine uses.
    Info,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["color", "pcd"])))]
struct DetectArgs {
    /// Colour image (PNG: RGB8; RGBA and grey accepted); needs --depth and --camera.
    #[arg(long)]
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
    #[arg(long, allow_negative_numbers = true)]
    depth_scale: Option<f64>,
    /// Which detector: the paper's edge-based handles, or the Pas & Platt baseline.
    #[arg(long, value_enum, default_value = "edge")]
    detector: edgegrasp::baselines::DetectorKind,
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
    /// Threads to detect the frame with (the same handles for any number).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: u16,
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
        } => match (scene, mjcf, camera) {
            (Some(scene), _, _) => commands::render_scene(&scene, &out),
            (None, Some(mjcf), Some(camera)) => {
                commands::render_model(&mjcf, &camera, &out, (width, height), hidden_groups)
            }
            _ => Err(Error::Usage(
                "render needs --mjcf and --camera, or --scene".into(),
            )),
        },
        Command::Scene {
            suite,
            index,
            out,
            preview,
            count,
        } => match (index, out, preview) {
            (Some(index), Some(out), _) => commands::scene(&suite, index, &out),
            (_, _, Some(path)) => commands::preview(&suite, &path, count),
            _ => Err(Error::Usage(
                "scene needs --index and --out, or --preview".into(),
            )),
        },
        Command::Detect(a) => {
            let source = match (a.pcd, a.color, a.depth, a.camera) {
                (Some(pcd), _, _, camera) => commands::FrameSource::Pcd { pcd, camera },
                (None, Some(color), Some(depth), Some(camera)) => commands::FrameSource::Images {
                    color,
                    depth,
                    camera,
                    depth_scale: a.depth_scale,
                },
                (None, Some(_), None, _) => {
                    return Err(Error::Usage("--color needs --depth".into()));
                }
                (None, Some(_), _, None) => {
                    return Err(Error::Usage("--color needs --camera".into()));
                }
                _ => {
                    return Err(Error::Usage(
                        "give --color, --depth and --camera, or --pcd".into(),
                    ));
                }
            };
            commands::detect(
                &source,
                a.detector,
                a.config.as_deref(),
                a.gripper.as_deref(),
                &a.out,
                a.debug.as_deref(),
                a.threads as usize,
            )
        }
        Command::Eval(EvalArgs {
            run: a,
            engine,
            shard,
            resume,
            grasps,
            timestep,
        }) => commands::eval(
            &a.suite,
            &a.out,
            &a.detector(grasps),
            a.jobs,
            commands::EvalOptions {
                engine,
                shard,
                resume,
                timestep,
            },
        ),
        Command::Export { suite, out, jobs } => commands::export(&suite, &out, jobs),
        Command::Merge { out, shards } => commands::merge(&shards, &out),
        Command::Clear(ClearArgs { run: a, shard }) => {
            commands::clear(&a.suite, &a.out, &a.detector(None), a.jobs, shard)
        }
        Command::Replay {
            scene,
            candidate,
            engine,
            detector,
            config,
            timestep,
            out,
        } => commands::replay(
            &scene,
            candidate,
            engine,
            detector,
            config.as_deref(),
            timestep,
            &out,
        ),
        Command::Ablate { run } => commands::ablate(&run),
        Command::Compare { runs, out } => commands::compare(&runs[0], &runs[1], &out),
        Command::Sweep { run, steps } => commands::sweep(&run, steps),
        Command::Stability { run: a, seeds } => {
            commands::stability(&a.suite, &a.out, &a.detector(None), a.jobs, seeds)
        }
        Command::Nightly {
            from_run: Some(run),
            baseline,
            suite,
            ..
        } => edgegrasp::eval::nightly::gate_run(&baseline, &suite, &run),
        Command::Nightly {
            baseline,
            out,
            suite,
            write_baseline,
            detector,
            external,
            clear,
            clear_baseline,
            from_run: None,
        } => commands::nightly(
            &baseline,
            &suite,
            &out.expect("clap requires --out without --from-run"),
            write_baseline,
            commands::detector_config(detector, None, &external.options(None))?,
            clear.as_deref().map(|suite| commands::ClearSection {
                suite,
                baseline: &clear_baseline,
            }),
        ),
        Command::Info => commands::info(),
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            let _ = e.print(); // --help, --version
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // What is wrong, up to the usage block (which is for --help),
            // on one line: "the following required arguments were not
            // provided: --depth <DEPTH>" keeps the argument it names.
            let text = e.to_string();
            let what: Vec<&str> = text
                .lines()
                .take_while(|l| !l.starts_with("Usage:"))
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("tip:"))
                .collect();
            let what = what.join(" ");
            let what = what.trim_start_matches("error: ");
            eprintln!("edgegrasp: {what} (see --help)");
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
