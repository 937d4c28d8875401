//! The `granular` command line; its benchmarks are in `bench.rs`.

mod bench;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand, ValueEnum};

use granular::run::{Control, RunOptions, run_scene};
use granular::scene::Scene;
use granular::stages::Backend;

#[derive(Parser)]
#[command(
    name = "granular",
    version,
    about = "Event-driven MD of heated granular gases"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (a preset name, a .toml file, or a run directory to resume).
    Run(RunArgs),
    /// Merge finished task directories of a run into ensemble averages, summary and figures.
    Merge {
        /// The run directory.
        dir: PathBuf,
    },
    /// Redraw the figures of a merged run directory (or of a `bench accuracy` directory) from
    /// its CSV and JSON files.
    Plot {
        /// The run directory.
        dir: PathBuf,
        /// Another run directory whose a_k(tau) are drawn beside this run's in
        /// `sonine_vs_tau` (the same scene under `--set method=dsmc`, say), for the e both have.
        #[arg(long)]
        beside: Option<PathBuf>,
    },
    /// Draw a slice of a particle snapshot (`snapshot_*.xyz` or `.xyz.gz` of a task directory):
    /// the particles with |z - L/2| < thickness / 2 projected on x-y, coloured by speed.
    PlotSnapshot {
        /// The snapshot file.
        file: PathBuf,
        /// Output image, PNG (or SVG if it ends in .svg); default FILE without .xyz[.gz] plus
        /// `_slice.png`.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Thickness of the slab around the mid-plane z = L/2, in diameters.
        #[arg(long, default_value_t = 4.0)]
        thickness: f64,
    },
    /// Scenes.
    #[command(subcommand)]
    Scene(SceneCommand),
    /// List the GPU adapters and their relevant features and limits.
    GpuInfo,
    /// Benchmarks.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Kinetic theory at given e from the linearised Sonine hierarchy (K = 8): T_ss from the
    /// energy balance, the collision frequency and a2..a5 for white noise, a2..a5 for the HCS.
    Theory(TheoryArgs),
}

#[derive(Args)]
struct TheoryArgs {
    /// A preset or scene file to take e, density, r, N and the noise law from (the flags
    /// below override it).
    scene: Option<String>,
    /// Coefficients of restitution, comma-separated (default: the scene's, else 0.8).
    #[arg(long, value_delimiter = ',')]
    e: Vec<f64>,
    /// Number density (default: the scene's, else 0.02).
    #[arg(long)]
    density: Option<f64>,
    /// Kick rate r of the thermostat (default: the scene's, else 0.001).
    #[arg(long)]
    r: Option<f64>,
    /// Number of particles (default: the scene's, else 500000).
    #[arg(long)]
    n: Option<usize>,
    /// Print one JSON line per e.
    #[arg(long)]
    json: bool,
    /// Also solve the hierarchy without its linearisation (the products a_k a_l of the
    /// collisional moments by quadrature, about 0.5 s per e): a second table, or the JSON's
    /// `nonlinear` field.
    #[arg(long)]
    nonlinear: bool,
}

#[derive(Subcommand)]
enum SceneCommand {
    /// Print a preset (quick, study, study-matched, cooling) as TOML, to copy and edit.
    Show {
        /// Preset name.
        name: String,
    },
}

#[derive(Args, Default)]
struct RunArgs {
    /// A preset (quick, study, study-matched, cooling), a scene file, or a run directory to resume.
    #[arg(default_value = "quick")]
    scene: String,
    /// Override a scene field, e.g. --set system.n=20000 --set run.restitution=[0.8,0.9].
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Output directory (default runs/<scene name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite a finished run.
    #[arg(long)]
    force: bool,
    /// Run only task K (0-based, seed-major; also from SLURM_ARRAY_TASK_ID), no merge.
    #[arg(long)]
    task: Option<usize>,
    /// Stage backend (also GRANULAR_BACKEND); overrides the scene's execution.backend.
    #[arg(long, value_enum)]
    backend: Option<Backend>,
    /// Worker threads (0: all cores); overrides execution.threads.
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // Mesa's Vulkan loader complains on headless machines without it; harmless otherwise.
        // SAFETY: single-threaded here, before any thread is started.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
    let cli = Cli::parse();
    let result = match cli.command {
        None => run(RunArgs {
            scene: "quick".into(),
            ..Default::default()
        }),
        Some(Command::Run(args)) => run(args),
        Some(Command::Merge { dir }) => merge(&dir),
        Some(Command::Plot { dir, beside }) => plot(&dir, beside.as_deref()),
        Some(Command::PlotSnapshot {
            file,
            out,
            thickness,
        }) => plot_snapshot(&file, out, thickness),
        Some(Command::Scene(SceneCommand::Show { name })) => Scene::preset(&name)
            .map(|s| print!("{}", s.to_toml()))
            .map_err(Into::into),
        Some(Command::GpuInfo) => {
            print!("{}", granular::stages::gpu_info());
            Ok(())
        }
        Some(Command::Bench(command)) => bench::run(command),
        Some(Command::Theory(args)) => theory(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The scene and output directory named by `granular run`'s argument.
fn resolve_scene(args: &RunArgs) -> anyhow::Result<(Scene, PathBuf)> {
    let arg = Path::new(&args.scene);
    let (scene, default_out) = if arg.join("scene.toml").is_file() {
        let path = arg.join("scene.toml");
        let text = std::fs::read_to_string(&path)?;
        (
            Scene::from_toml(&text, &path.display().to_string())?,
            Some(arg.to_path_buf()),
        )
    } else if arg.extension().is_some_and(|e| e == "toml") || arg.is_file() {
        let text = std::fs::read_to_string(arg)
            .with_context(|| format!("reading scene file {}", arg.display()))?;
        (Scene::from_toml(&text, &arg.display().to_string())?, None)
    } else {
        (Scene::preset(&args.scene)?, None)
    };
    let mut scene = scene.with_overrides(&args.sets)?;
    let backend = match (&args.backend, std::env::var("GRANULAR_BACKEND")) {
        (Some(b), _) => Some(*b),
        (None, Ok(v)) => Some(
            Backend::from_str(&v, true)
                .map_err(|_| anyhow::anyhow!("GRANULAR_BACKEND={v}: expected cpu, gpu or auto"))?,
        ),
        (None, Err(_)) => None,
    };
    if let Some(b) = backend {
        scene.execution.backend = b;
    }
    if let Some(t) = args.threads {
        scene.execution.threads = t;
    }
    scene.validate()?;
    let out = args
        .out
        .clone()
        .or(default_out)
        .unwrap_or_else(|| PathBuf::from("runs").join(&scene.name));
    Ok((scene, out))
}

fn run(args: RunArgs) -> anyhow::Result<()> {
    let (scene, out) = resolve_scene(&args)?;
    let task = match (args.task, std::env::var("SLURM_ARRAY_TASK_ID")) {
        (Some(k), _) => Some(k),
        (None, Ok(v)) => Some(
            v.parse()
                .with_context(|| format!("SLURM_ARRAY_TASK_ID={v} is not a task number"))?,
        ),
        (None, Err(_)) => None,
    };
    let opts = RunOptions {
        force: args.force,
        task,
        quiet: args.quiet,
    };
    let control = Control::with_signal_handlers()?;
    let started = std::time::Instant::now();
    if let Some(summary) = run_scene(&scene, &out, &opts, control)? {
        print_summary(&summary)?;
        eprintln!(
            "run {} finished in {:.1} s: {} (figures in {})",
            scene.name,
            started.elapsed().as_secs_f64(),
            out.display(),
            out.join("figures").display()
        );
    }
    Ok(())
}

fn plot(dir: &Path, beside: Option<&Path>) -> anyhow::Result<()> {
    let files = if dir.join("density.csv").is_file() && !dir.join("timeseries.csv").is_file() {
        let rows = granular::density::read_csv(&dir.join("density.csv"))?;
        for f in granular::density::write_fits(dir, &rows)? {
            println!("{}", serde_json::to_string(&f)?);
        }
        granular::plot::plot_density(dir, &rows)?
    } else if dir.join("accuracy.csv").is_file() && !dir.join("timeseries.csv").is_file() {
        let rows = granular::accuracy::read_csv(&dir.join("accuracy.csv"))?;
        for f in granular::accuracy::write_fits(dir, &rows)? {
            println!("{}", serde_json::to_string(&f)?);
        }
        granular::plot::plot_accuracy(dir, &rows)?
    } else {
        granular::plot::plot_run_dir_beside(dir, beside)?
    };
    for f in files {
        println!("{}", f.display());
    }
    Ok(())
}

fn plot_snapshot(file: &Path, out: Option<PathBuf>, thickness: f64) -> anyhow::Result<()> {
    let out = out.unwrap_or_else(|| {
        let name = file.file_name().map_or_else(String::new, |n| {
            let n = n.to_string_lossy();
            let n = n.strip_suffix(".gz").unwrap_or(&n);
            n.strip_suffix(".xyz").unwrap_or(n).to_string()
        });
        file.with_file_name(format!("{name}_slice.png"))
    });
    let drawn = granular::plot::plot_snapshot(file, &out, thickness)?;
    eprintln!("{drawn} particles in the slice");
    println!("{}", out.display());
    Ok(())
}

fn merge(dir: &Path) -> anyhow::Result<()> {
    let summary = granular::run::merge::merge_dir(dir)?;
    print_summary(&summary)
}

fn print_summary(summary: &Path) -> anyhow::Result<()> {
    let md = summary.with_file_name("summary.md");
    print!("{}", std::fs::read_to_string(&md)?);
    Ok(())
}

fn theory(args: &TheoryArgs) -> anyhow::Result<()> {
    use granular::theory::report::{
        Gas, TheoryRow, nonlinear_header, nonlinear_row, nonlinear_text, theory_header, theory_row,
        theory_text,
    };
    let mut gas = Gas::default();
    let mut es = vec![0.8];
    if let Some(scene) = &args.scene {
        let (scene, _) = resolve_scene(&RunArgs {
            scene: scene.clone(),
            ..Default::default()
        })?;
        gas = Gas {
            density: scene.system.density,
            r: scene.thermostat.r,
            n: scene.system.n,
            noise: scene.thermostat.noise,
        };
        es = scene.run.restitution.clone();
    }
    if !args.e.is_empty() {
        es = args.e.clone();
    }
    gas.density = args.density.unwrap_or(gas.density);
    gas.r = args.r.unwrap_or(gas.r);
    gas.n = args.n.unwrap_or(gas.n);
    if let Some(e) = es.iter().find(|e| !(0.0..=1.0).contains(*e)) {
        anyhow::bail!("--e {e}: the coefficient of restitution must lie in [0, 1]");
    }
    let mut rows: Vec<TheoryRow> = es.iter().map(|&e| theory_row(e, &gas)).collect();
    if args.nonlinear {
        for row in &mut rows {
            row.nonlinear = Some(nonlinear_row(row.e));
        }
    }
    if args.json {
        for row in &rows {
            println!("{}", serde_json::to_string(row)?);
        }
        return Ok(());
    }
    println!("{}", theory_header(&gas));
    for row in &rows {
        println!("{}", theory_text(row));
    }
    if es.iter().any(|&e| e < 0.6) && !args.nonlinear {
        println!(
            "\nNote: at e < 0.6 the HCS's Sonine series is far from converged (its a_k change by 4e-4 from K = 7 to 8 already at e = 0.6, and the expansion breaks down from e ~ 0.4); `--nonlinear` prints the truncation's size."
        );
    }
    if args.nonlinear {
        println!("\n{}", nonlinear_header());
        for row in &rows {
            if let Some(n) = &row.nonlinear {
                println!("{}", nonlinear_text(row.e, n));
            }
        }
    }
    Ok(())
}
