//! `granular bench`: its subcommands' arguments and what each runs.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::{Args, Subcommand};

use granular::bench::{EngineBenchOptions, EngineKind, Versus, run_engine, run_versus};
use granular::engine::Regime;
use granular::stages::Backend;

use crate::{RunArgs, resolve_scene};

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Cost of the event-driven core (JSON lines).
    Engine(EngineBenchArgs),
    /// Cost of the per-step stages, CPU against GPU (JSON lines).
    Stages(StagesBenchArgs),
    /// Run time against error as the kick interval dt varies (CSV).
    Accuracy(AccuracyArgs),
    /// Cost of the DSMC per collision on one core (JSON lines).
    Dsmc(DsmcBenchArgs),
    /// The finite-density correction: MD at a list of densities against the DSMC and the
    /// hierarchy, extrapolated to n -> 0 (density.csv, density_fit.json, figure).
    Density(DensityArgs),
}

/// `granular bench density`; the defaults and their reasons are
/// `granular::density::DensityOptions`'s.
#[derive(Args)]
pub struct DensityArgs {
    /// The base scene (r, the noise law, backend and threads come from it).
    #[arg(default_value = "study-matched")]
    scene: String,
    /// Override a field of the base scene, e.g. --set thermostat.r=0.002.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Values of e (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.8, 0.95])]
    e: Vec<f64>,
    /// MD number densities (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.005, 0.01, 0.02, 0.05, 0.1, 0.2])]
    density: Vec<f64>,
    /// Box side in Enskog mean free paths that N is chosen for.
    #[arg(long, default_value_t = 10.0)]
    mean_free_paths: f64,
    /// Smallest MD N.
    #[arg(long, default_value_t = 10_000)]
    min_n: usize,
    /// Largest MD N.
    #[arg(long, default_value_t = 100_000)]
    max_n: usize,
    /// DENSITY=N: run N particles at that density instead of the chosen N (repeat for several
    /// N at one density). Without it: the N check, 0.1=10000 and 0.1=40000, where 0.1 is one of
    /// --density.
    #[arg(long, value_name = "DENSITY=N")]
    n_at: Vec<String>,
    /// Samples N x window x seeds per MD point.
    #[arg(long, default_value_t = 1.5e7)]
    samples: f64,
    /// Seeds per point.
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    /// Kicks per mean free time of the MD.
    #[arg(long, default_value_t = 40.0)]
    kpft: f64,
    /// Settle window in temperature relaxation times 2 / (1 - e^2).
    #[arg(long, default_value_t = 2.0)]
    settle: f64,
    /// Smallest settle window (collisions per particle).
    #[arg(long, default_value_t = 10.0)]
    settle_min: f64,
    /// Leave out the DSMC points.
    #[arg(long)]
    no_dsmc: bool,
    /// Density of the DSMC point.
    #[arg(long, default_value_t = 0.02)]
    dsmc_density: f64,
    /// N of the DSMC point.
    #[arg(long, default_value_t = 100_000)]
    dsmc_n: usize,
    /// Samples N x window x seeds of the DSMC point.
    #[arg(long, default_value_t = 3e7)]
    dsmc_samples: f64,
    /// Kicks per mean free time of the DSMC (0: the continuum thermostat).
    #[arg(long, default_value_t = 0.0)]
    dsmc_kpft: f64,
    /// Worker threads (0: all cores); overrides execution.threads.
    #[arg(long)]
    threads: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "runs/density")]
    out: PathBuf,
}

/// The gas of a benchmark's heated modes: at the steady temperature of e and r.
#[derive(Args)]
struct HeatedGas {
    /// Restitution e of the heated modes' gas.
    #[arg(long, default_value_t = 0.8)]
    e: f64,
    /// Heating strength r of the heated modes' thermostat (the study's).
    #[arg(long, default_value_t = 0.001)]
    r: f64,
}

#[derive(Args)]
pub struct DsmcBenchArgs {
    /// Particle counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![100_000])]
    n: Vec<usize>,
    /// Kick intervals dt (comma-separated; 0: the continuum thermostat): the gas at the steady
    /// temperature of `--e` and `--r`, kicked by the CPU stages every dt. Without it, the
    /// elastic mode (e = 1, T = 1).
    #[arg(long, value_delimiter = ',')]
    kick_dt: Vec<f64>,
    #[command(flatten)]
    gas: HeatedGas,
    /// Collisions per measurement.
    #[arg(long, default_value_t = 2e7)]
    work: f64,
}

#[derive(Args)]
pub struct AccuracyArgs {
    /// The base scene (N, density, r, noise, seeds, backend come from it).
    #[arg(default_value = "quick")]
    scene: String,
    /// Override a field of the base scene, e.g. --set system.n=2000.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Values of e (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.8, 0.95])]
    e: Vec<f64>,
    /// Kicks per mean free time (comma-separated), dt = 1 / (K omega(T_ss)).
    #[arg(long, value_delimiter = ',', default_values_t = vec![300.0, 100.0, 40.0, 10.0, 3.0, 1.0])]
    kpft: Vec<f64>,
    /// Collisions per particle discarded before the window.
    #[arg(long, default_value_t = 10.0)]
    settle: f64,
    /// Collisions per particle in the averaging window.
    #[arg(long, default_value_t = 100.0)]
    window: f64,
    /// Particle numbers (comma-separated; default: the scene's N).
    #[arg(long, value_delimiter = ',')]
    n: Vec<usize>,
    /// Samples N x window x seeds per point: sets seeds (>= 1) and then the window for each N.
    #[arg(long)]
    samples: Option<f64>,
    /// Stage backends (comma-separated: cpu, gpu, gpu-f32; default: the scene's).
    #[arg(long, value_delimiter = ',')]
    backend: Vec<Backend>,
    /// Output directory.
    #[arg(long, default_value = "runs/accuracy")]
    out: PathBuf,
}

#[derive(Args)]
pub struct StagesBenchArgs {
    /// Particle counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = granular::bench::stages::DEFAULT_NS.to_vec())]
    n: Vec<usize>,
    /// CPU thread counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![1, 2])]
    threads: Vec<usize>,
    /// Print JSON lines only (notes go to stderr either way).
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct EngineBenchArgs {
    /// Particle counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![100_000])]
    n: Vec<usize>,
    /// Thread counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![1])]
    threads: Vec<usize>,
    /// Kick intervals dt (comma-separated): run the kicked mode, the study's regime (the gas
    /// at the steady temperature of `--e` and `--r`, kicked by the real CPU stages every dt;
    /// 0.04 is the study's step). Without it, the elastic mode.
    #[arg(long, value_delimiter = ',')]
    kick_dt: Vec<f64>,
    #[command(flatten)]
    gas: HeatedGas,
    /// Number density n of the gas (the study's 0.02; `bench density`'s dilute points go down
    /// to 0.0025).
    #[arg(long, default_value_t = granular::bench::DENSITY)]
    density: f64,
    /// Regimes of the synchronised engine (comma-separated): `auto` (its own choice per call),
    /// `sweep`, `near-list` or `swept-boxes`.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = vec![Regime::Auto])]
    regime: Vec<Regime>,
    /// Work per measurement: collisions (elastic) or particle-steps (kicked).
    #[arg(long, default_value_t = 2e6)]
    work: f64,
    /// Engines (comma-separated): `synced` (substeps with a global skin, the thermostat's
    /// engine), `swept` (substeps with per-particle swept boxes, the unheated runs' engine)
    /// and/or `free-flight` (asynchronous cell crossings). Default: the one each mode uses in
    /// runs (swept for elastic, synced for kicked).
    #[arg(long, value_enum, value_delimiter = ',')]
    engine: Vec<EngineKind>,
    /// Cell sides of the free-flight engine, or column sides of the swept-box engine, in
    /// diameters (comma-separated); default the engine's own.
    #[arg(long, value_delimiter = ',')]
    cell_width: Vec<f64>,
    /// Substep reaches of the swept-box engine (diameters travelled at the rms speed per
    /// substep; comma-separated); default its own.
    #[arg(long, value_delimiter = ',')]
    reach: Vec<f64>,
    /// Compare, side by side in one run, with an engine whose KEY is VALUE: `cell-width=W`
    /// (swept, free-flight), `reach=R` (swept), `min-cell-width=W`, `max-skin=D` or
    /// `regime=sweep|near-list|auto` (synced).
    /// The two engines take turns on copies of the same start; prints one comparison row per
    /// measurement instead of the usual one.
    #[arg(long, value_name = "KEY=VALUE")]
    versus: Option<Versus>,
    /// Print JSON lines only.
    #[arg(long)]
    json: bool,
}

/// Run the benchmark `command` names.
pub fn run(command: BenchCommand) -> anyhow::Result<()> {
    match command {
        BenchCommand::Engine(args) => bench_engine(&args),
        BenchCommand::Stages(args) => bench_stages(&args),
        BenchCommand::Accuracy(args) => bench_accuracy(args),
        BenchCommand::Dsmc(args) => bench_dsmc(&args),
        BenchCommand::Density(args) => bench_density(args),
    }
}

fn bench_accuracy(args: AccuracyArgs) -> anyhow::Result<()> {
    let (base, _) = resolve_scene(&RunArgs {
        scene: args.scene.clone(),
        sets: args.sets.clone(),
        ..Default::default()
    })?;
    let opts = granular::accuracy::AccuracyOptions {
        restitution: args.e.clone(),
        kicks_per_free_time: args.kpft.clone(),
        settle_tau: args.settle,
        window_tau: args.window,
        ns: args.n.clone(),
        samples: args.samples,
        backends: args.backend.clone(),
    };
    let rows = granular::accuracy::run(&base, &opts, &args.out)?;
    for r in &rows {
        println!("{}", serde_json::to_string(r)?);
    }
    for f in granular::accuracy::fit_groups(&rows) {
        println!("{}", serde_json::to_string(&f)?);
    }
    eprintln!("wrote {}", args.out.join("accuracy.csv").display());
    Ok(())
}

fn bench_density(args: DensityArgs) -> anyhow::Result<()> {
    let (base, _) = resolve_scene(&RunArgs {
        scene: args.scene.clone(),
        sets: args.sets.clone(),
        threads: args.threads,
        ..Default::default()
    })?;
    let n_at = args
        .n_at
        .iter()
        .map(|s| {
            let parsed = s
                .split_once('=')
                .and_then(|(d, n)| Some((d.trim().parse().ok()?, n.trim().parse().ok()?)));
            parsed.with_context(|| {
                format!("--n-at {s}: expected DENSITY=N, a number and a whole number, e.g. --n-at 0.1=40000")
            })
        })
        .collect::<anyhow::Result<Vec<(f64, usize)>>>()?;
    // The default N check applies where its density is run (a series of other densities
    // needs no --n-at to leave it out).
    let n_at = if args.n_at.is_empty() {
        granular::density::DensityOptions::default()
            .n_at
            .into_iter()
            .filter(|&(d, _)| args.density.iter().any(|&x| (x - d).abs() < 1e-12))
            .collect()
    } else {
        n_at
    };
    let opts = granular::density::DensityOptions {
        restitution: args.e,
        densities: args.density,
        mean_free_paths: args.mean_free_paths,
        min_n: args.min_n,
        max_n: args.max_n,
        n_at,
        samples: args.samples,
        seeds: args.seeds,
        kicks_per_free_time: args.kpft,
        settle_relaxation_times: args.settle,
        settle_min: args.settle_min,
        dsmc: !args.no_dsmc,
        dsmc_density: args.dsmc_density,
        dsmc_n: args.dsmc_n,
        dsmc_samples: args.dsmc_samples,
        dsmc_kicks_per_free_time: args.dsmc_kpft,
    };
    let rows = granular::density::run(&base, &opts, &args.out)?;
    for r in &rows {
        println!("{}", serde_json::to_string(r)?);
    }
    for f in granular::density::fit::fit_series(&rows) {
        println!("{}", serde_json::to_string(&f)?);
    }
    eprintln!("wrote {}", args.out.join("density.csv").display());
    Ok(())
}

fn bench_dsmc(args: &DsmcBenchArgs) -> anyhow::Result<()> {
    let dts: Vec<Option<f64>> = if args.kick_dt.is_empty() {
        vec![None]
    } else {
        args.kick_dt.iter().map(|&d| Some(d)).collect()
    };
    for &n in &args.n {
        for &kick_dt in &dts {
            let row = granular::dsmc::bench::run(&granular::dsmc::bench::DsmcBenchOptions {
                n,
                restitution: args.gas.e,
                r: args.gas.r,
                kick_dt,
                work: args.work,
            })?;
            println!("{}", serde_json::to_string(&row)?);
        }
    }
    Ok(())
}

fn bench_stages(args: &StagesBenchArgs) -> anyhow::Result<()> {
    let report = granular::bench::stages::run(&args.n, &args.threads)?;
    for note in &report.notes {
        eprintln!("note: {note}");
    }
    for row in &report.rows {
        println!("{}", row.json());
    }
    if !args.json {
        eprintln!(
            "{:>8} {:>10} {:>8} {:>8} {:>10}",
            "n", "stage", "backend", "threads", "ms"
        );
        for r in &report.rows {
            eprintln!(
                "{:>8} {:>10} {:>8} {:>8} {:>10.3}",
                r.n, r.stage, r.backend, r.threads, r.ms
            );
        }
    }
    Ok(())
}

fn bench_engine(args: &EngineBenchArgs) -> anyhow::Result<()> {
    if !(args.density > 0.0 && args.density <= 0.5) {
        anyhow::bail!(
            "--density {}: a density must lie in (0, 0.5] (the random placement's reach); give \
             e.g. --density 0.02",
            args.density
        );
    }
    let engines = if args.engine.is_empty() {
        vec![if !args.kick_dt.is_empty() {
            EngineKind::Synced
        } else {
            EngineKind::Swept
        }]
    } else {
        args.engine.clone()
    };
    if let Some(versus) = args.versus {
        for &engine in &engines {
            versus.check(engine).map_err(anyhow::Error::msg)?;
        }
    }
    let widths: Vec<Option<f64>> = if args.cell_width.is_empty() {
        vec![None]
    } else {
        args.cell_width.iter().map(|&w| Some(w)).collect()
    };
    let dts: Vec<Option<f64>> = if args.kick_dt.is_empty() {
        vec![None]
    } else {
        args.kick_dt.iter().map(|&d| Some(d)).collect()
    };
    for &n in &args.n {
        for (&engine, &kick_dt) in engines.iter().flat_map(|e| dts.iter().map(move |d| (e, d))) {
            let (threads, widths) = match engine {
                // The free-flight engine is sequential and the synced one has no cell width.
                EngineKind::FreeFlight => (&[1][..], &widths[..]),
                EngineKind::Swept => (&args.threads[..], &widths[..]),
                EngineKind::Synced => (&args.threads[..], &[None][..]),
            };
            let reaches: Vec<Option<f64>> = if engine == EngineKind::Swept && !args.reach.is_empty()
            {
                args.reach.iter().map(|&r| Some(r)).collect()
            } else {
                vec![None]
            };
            let regimes = match engine {
                EngineKind::Synced => &args.regime[..],
                _ => &[Regime::Auto][..],
            };
            for (&threads, &regime) in threads
                .iter()
                .flat_map(|t| regimes.iter().map(move |r| (t, r)))
            {
                for (&cell_width, &reach) in widths
                    .iter()
                    .flat_map(|w| reaches.iter().map(move |r| (w, r)))
                {
                    let opts = EngineBenchOptions {
                        density: args.density,
                        threads,
                        kick_dt,
                        work: args.work,
                        cell_width,
                        reach,
                        restitution: args.gas.e,
                        r: args.gas.r,
                        regime,
                        ..EngineBenchOptions::new(n, engine)
                    };
                    let (json, summary) = match args.versus {
                        Some(versus) => {
                            let row = run_versus(&opts, versus);
                            (serde_json::to_string(&row)?, row.summary())
                        }
                        None => {
                            let row = run_engine(&opts);
                            (serde_json::to_string(&row)?, row.summary())
                        }
                    };
                    println!("{json}");
                    if !args.json {
                        eprintln!("{summary}");
                    }
                }
            }
        }
    }
    Ok(())
}
