//! The `granular` command line.

use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use granular::bench::{EngineBenchOptions, run_engine};
use granular::engine::{Engine, EngineConfig};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::theory::collision_frequency;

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
    /// Relax an elastic gas and print T, tau and the collision rate against Enskog theory.
    Run(RunArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
}

#[derive(Args)]
struct RunArgs {
    /// Number of particles N.
    #[arg(long, default_value_t = 10_000)]
    n: usize,
    /// Number density n.
    #[arg(long, default_value_t = 0.02)]
    density: f64,
    /// Collisions per particle to run (tau).
    #[arg(long, default_value_t = 20.0)]
    tau: f64,
    /// Seed of the initial state.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Cost of the event-driven core (JSON lines).
    Engine(EngineBenchArgs),
}

#[derive(Args)]
struct EngineBenchArgs {
    /// Particle counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![100_000])]
    n: Vec<usize>,
    /// Thread counts (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![1])]
    threads: Vec<usize>,
    /// Kick interval dt: runs the kicked mode (e = 0.9, dt = 1/40 of the mean free time).
    /// Without it, the elastic mode.
    #[arg(long)]
    kick_dt: Option<f64>,
    /// Work per measurement: collisions (elastic) or particle-steps (kicked).
    #[arg(long, default_value_t = 2e6)]
    work: f64,
    /// Print JSON lines only.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run(&RunArgs {
            n: 10_000,
            density: 0.02,
            tau: 20.0,
            seed: 1,
        }),
        Some(Command::Run(args)) => run(&args),
        Some(Command::Bench(BenchCommand::Engine(args))) => bench_engine(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &RunArgs) -> anyhow::Result<()> {
    let mut state = initial_state(&InitConfig {
        n: args.n,
        density: args.density,
        velocities: VelocityLaw::Uniform { half_width: 1.0 },
        placement: Placement::Random,
        seed: args.seed,
    })?;
    let mut engine = Engine::new(EngineConfig::default());
    let t0 = std::time::Instant::now();
    println!(
        "{:>10} {:>10} {:>12} {:>12} {:>8}",
        "t", "tau", "T", "rate", "enskog"
    );
    let mut last = (0.0, 0);
    while state.tau() < args.tau {
        engine.advance(&mut state, 5.0)?;
        let rate =
            2.0 * (state.collisions - last.1) as f64 / state.len() as f64 / (state.time - last.0);
        let theory = collision_frequency(state.density(), state.temperature(), 0.0);
        println!(
            "{:>10.2} {:>10.3} {:>12.6} {:>12.6} {:>8.4}",
            state.time,
            state.tau(),
            state.temperature(),
            rate,
            rate / theory
        );
        last = (state.time, state.collisions);
    }
    eprintln!(
        "{} collisions in {:.2} s ({:.2} us per collision)",
        state.collisions,
        t0.elapsed().as_secs_f64(),
        t0.elapsed().as_secs_f64() * 1e6 / state.collisions as f64
    );
    Ok(())
}

fn bench_engine(args: &EngineBenchArgs) -> anyhow::Result<()> {
    for &n in &args.n {
        for &threads in &args.threads {
            let row = run_engine(&EngineBenchOptions {
                n,
                threads,
                kick_dt: args.kick_dt,
                work: args.work,
                seed: 1,
            });
            println!("{}", serde_json::to_string(&row)?);
            if !args.json {
                eprintln!(
                    "n={} mode={} threads={}: {:.2} us/collision{}",
                    row.n,
                    row.mode,
                    row.threads,
                    row.us_per_collision,
                    row.ns_per_particle_step
                        .map(|x| format!(", {x:.1} ns/particle-step"))
                        .unwrap_or_default()
                );
            }
        }
    }
    Ok(())
}
