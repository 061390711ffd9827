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
    /// Render a model camera to color.png, depth.png (uint16 mm), camera.json and segmentation.png.
    Render {
        /// MJCF model file.
        #[arg(long)]
        mjcf: PathBuf,
        /// Name of the camera in the model.
        #[arg(long)]
        camera: String,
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
    /// Print the MuJoCo version and the off-screen GL backend this machine uses.
    Info,
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render {
            mjcf,
            camera,
            out,
            width,
            height,
            hidden_groups,
        } => {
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
        Command::Info => {
            mujoco::init()?;
            println!("edgegrasp {}", env!("CARGO_PKG_VERSION"));
            println!("MuJoCo {}", mujoco::version_string());
            println!("off-screen GL: {}", mujoco::gl_backend()?);
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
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
