//! Molecular chaos, measured in a heated gas (`granular::chaos`; docs/density.md, "Molecular
//! chaos, measured"):
//!
//! ```sh
//! cargo run --release --example molecular_chaos -- method=md n=20000 density=0.005 e=0.8 \
//!     kpft=40 settle=20 window=100 seeds=8 first=1 threads=1
//! ```
//!
//! Each seed: Gaussian velocities at the energy balance's T_ss, the matched kicks (variance
//! r/12 per unit time, r = 0.001) every dt = 1 / (kpft omega), `settle` collisions per particle
//! to reach the steady state, then `window` of them measured. Every advance between two kicks
//! is one measurement: the change of the power sums S_k = sum |v|^(2k) (k = 1, 2, 3) it made
//! against the Boltzmann collision operator's prediction for the velocities at its start and
//! end (`pairs` random pairs each). Printed per seed and over the seeds (mean +- standard
//! error): R_1, R_2, R_3 (observed / predicted change per collision, 1 under molecular
//! chaos), the collision rate over Enskog's (chi of Carnahan-Starling), the shift of T_ss
//! that these two imply through the energy balance, `(rate R_1)^(-2/3) - 1`, the same shift
//! read off the snapshots' T (against the hierarchy's balance, as `bench density`), and the
//! snapshots' a2; then how the hierarchy's a2 answers each moment's loss scaled alone
//! (`sonine_hierarchy_scaled`).
//! `method=dsmc` runs the same with the DSMC, which is chaotic by construction: the control.
//! The CSV on stdout has one row per seed; `molecular_chaos fit FILE...` pools the rows of each
//! (method, e, density) and extrapolates the MD's to n -> 0 as `granular bench density` does (the
//! polynomial model, then the ring model).
//! (`t_rel` is against the Enskog balance of the measured distribution; `bench density`'s
//! T_ss / T_Enskog uses the hierarchy's a2, a3: it is t_rel - (a2 - a2_hierarchy) / 8 to first
//! order.)

use granular::chaos::{ChaosTally, Probe};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::run::protocol;
use granular::scene::{Method, Scene};
use granular::stages::{CpuStages, KickParams, NoiseLaw, Stages};
use granular::statistics;
use granular::theory::{self, State as Th};
use rayon::prelude::*;

#[derive(Clone, Debug)]
struct Opts {
    dsmc: bool,
    n: usize,
    density: f64,
    e: f64,
    kpft: f64,
    settle: f64,
    window: f64,
    seeds: u64,
    first: u64,
    pairs: usize,
    threads: usize,
}

fn parse(args: &[String]) -> Result<Opts, String> {
    let mut o = Opts {
        dsmc: false,
        n: 20_000,
        density: 0.005,
        e: 0.8,
        kpft: 40.0,
        settle: 20.0,
        window: 100.0,
        seeds: 8,
        first: 1,
        pairs: 0,
        threads: 1,
    };
    for arg in args {
        let (k, v) = arg
            .split_once('=')
            .ok_or(format!("`{arg}`: arguments are key=value"))?;
        let bad = || format!("`{arg}`: not a number");
        match k {
            "method" => {
                o.dsmc = match v {
                    "md" => false,
                    "dsmc" => true,
                    _ => return Err(format!("`{arg}`: the methods are md and dsmc")),
                }
            }
            "n" => o.n = v.parse().map_err(|_| bad())?,
            "density" => o.density = v.parse().map_err(|_| bad())?,
            "e" => o.e = v.parse().map_err(|_| bad())?,
            "kpft" => o.kpft = v.parse().map_err(|_| bad())?,
            "settle" => o.settle = v.parse().map_err(|_| bad())?,
            "window" => o.window = v.parse().map_err(|_| bad())?,
            "seeds" => o.seeds = v.parse().map_err(|_| bad())?,
            "first" => o.first = v.parse().map_err(|_| bad())?,
            "pairs" => o.pairs = v.parse().map_err(|_| bad())?,
            "threads" => o.threads = v.parse().map_err(|_| bad())?,
            _ => return Err(format!("unknown key `{k}`")),
        }
    }
    if o.pairs == 0 {
        o.pairs = o.n;
    }
    Ok(o)
}

/// One seed's tally, the mean a2 of its snapshots (each advance's start and end) and their
/// mean T over the energy balance's (`bench density`'s T_ss / T_Enskog - 1).
fn run_seed(
    o: &Opts,
    seed: u64,
) -> Result<(ChaosTally, f64, f64), Box<dyn std::error::Error + Send + Sync>> {
    let (r, noise) = (0.001, NoiseLaw::Matched);
    let [a2_th, a3_th, _, _] = theory::white_noise_sonine(o.e);
    let heating = theory::heating_rate(r, o.n, noise);
    let t_th = theory::steady_temperature(o.density, o.e, heating, a2_th, a3_th);
    let dt = 1.0 / (o.kpft * theory::collision_frequency(o.density, t_th, a2_th));
    let mut s = initial_state(&InitConfig {
        n: o.n,
        density: o.density,
        velocities: VelocityLaw::Gaussian { temperature: t_th },
        placement: if o.dsmc {
            Placement::Lattice
        } else {
            Placement::Random
        },
        seed,
    })?;
    // The program's own choice of dynamics for a heated task of this scene (the synchronised
    // engine, or the DSMC with the stages' discrete kicks).
    let mut scene = Scene::preset("quick")?;
    scene.method = if o.dsmc { Method::Dsmc } else { Method::Md };
    scene.system.density = o.density;
    scene.thermostat.dt = dt;
    let mut dynamics = protocol::dynamics(&scene, true, o.e, seed, false);
    let mut stages = CpuStages::new(Some(1))?;
    let mut probe = Probe::new(o.e, o.density, o.n, o.pairs, seed);
    let mut step = 0u64;
    let tau_of = |c: u64| 2.0 * c as f64 / o.n as f64;
    while tau_of(dynamics.counters().collisions) < o.settle + o.window {
        let kick = KickParams {
            seed,
            step,
            amplitude: KickParams::amplitude_for(r, dt),
            noise,
        };
        stages.step(&mut s.vel, &s.id, Some(&kick), false)?;
        step += 1;
        if tau_of(dynamics.counters().collisions) >= o.settle {
            probe.advance(dynamics.as_mut(), &mut s, dt)?;
        } else {
            dynamics.advance(&mut s, dt)?;
        }
    }
    let (a2, t) = probe.snapshot_means();
    Ok((probe.tally, a2, t / t_th - 1.0))
}

/// The observables of a seed, in the CSV's order after its labels.
const NAMES: [&str; 7] = [
    "R1",
    "R2",
    "R3",
    "rate_over_enskog",
    "t_rel",
    "t_rel_snapshots",
    "a2",
];

fn measure(o: &Opts) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(o.threads)
        .build_global()?;
    eprintln!("{o:?}");
    let runs: Vec<_> = (o.first..o.first + o.seeds)
        .into_par_iter()
        .map(|seed| run_seed(o, seed).map(|r| (seed, r)))
        .collect::<Result<_, _>>()?;
    println!(
        "method,e,density,n,kpft,seed,{},collisions",
        NAMES.join(",")
    );
    let method = if o.dsmc { "dsmc" } else { "md" };
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); NAMES.len()];
    for (seed, (tally, a2, t_snap)) in &runs {
        let (r, rate) = tally.ratios();
        // The energy balance heating = rate x loss per collision, with T^(3/2) in the loss
        // rate: the collisions' own deviation from Enskog's shifts T_ss by this much.
        let t_rel = (rate * r[0]).powf(-2.0 / 3.0) - 1.0;
        let row = [r[0], r[1], r[2], rate, t_rel, *t_snap, *a2];
        println!(
            "{method},{},{},{},{},{seed},{},{:.0}",
            o.e,
            o.density,
            o.n,
            o.kpft,
            row.map(|x| format!("{x:.7}")).join(","),
            tally.collisions
        );
        for (c, x) in cols.iter_mut().zip(row) {
            c.push(x);
        }
    }
    for (name, c) in NAMES.iter().zip(&cols) {
        let (m, se) = statistics::over_seeds(c, 0.0);
        eprintln!("{name:>18} = {m:.6} +- {se:.6}");
    }
    eprintln!(
        "{:>18} = {:.6} (the hierarchy, K = 8)",
        "a2 of Boltzmann",
        theory::white_noise_sonine(o.e)[0]
    );
    // How a2 would answer a collisional moment p scaled by 1 + eps_p alone: the signs
    // alternate and the sizes fall slowly, so R_1..R_3 alone do not fix a2's shift.
    let a2_at = |scale: &[f64]| theory::sonine_hierarchy_scaled(o.e, Th::WhiteNoise, 8, scale).a[0];
    let h = 1e-4;
    let slopes: Vec<String> = (1..=5)
        .map(|p| {
            let mut scale = vec![1.0; p];
            scale[p - 1] += h;
            format!("{:+.3}", (a2_at(&scale) - a2_at(&[])) / h)
        })
        .collect();
    eprintln!(
        "{:>18} = {} (p = 1..5)",
        "d a2 / d eps_p",
        slopes.join(", ")
    );
    Ok(())
}

/// `fit FILE...`: the seeds of every (method, e, density) pooled (mean +- standard error over
/// the seeds), then each observable of the MD extrapolated to n -> 0 as `bench density` does
/// (linear, or quadratic where chi^2 resolves it; `statistics::density::extrapolate`).
fn fit(files: &[String]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    type Key = (String, String, String);
    let mut groups: std::collections::BTreeMap<Key, Vec<Vec<f64>>> = Default::default();
    for f in files {
        let mut rdr = csv::Reader::from_path(f).map_err(|e| format!("{f}: {e}"))?;
        for rec in rdr.records() {
            let rec = rec?;
            let key = (rec[0].to_string(), rec[1].to_string(), rec[2].to_string());
            let vals = (6..6 + NAMES.len())
                .map(|k| rec[k].parse::<f64>())
                .collect::<Result<Vec<_>, _>>()?;
            groups.entry(key).or_default().push(vals);
        }
    }
    println!(
        "method,e,density,seeds,{}",
        NAMES.map(|n| format!("{n},{n}_err")).join(",")
    );
    // Per e: (density, each observable's mean and error).
    type Point = (f64, Vec<(f64, f64)>);
    let mut series: std::collections::BTreeMap<String, Vec<Point>> = Default::default();
    for ((method, e, density), rows) in &groups {
        let stats: Vec<(f64, f64)> = (0..NAMES.len())
            .map(|k| statistics::over_seeds(&rows.iter().map(|r| r[k]).collect::<Vec<_>>(), 0.0))
            .collect();
        let cells: Vec<String> = stats
            .iter()
            .map(|(m, s)| format!("{m:.6},{s:.6}"))
            .collect();
        println!("{method},{e},{density},{},{}", rows.len(), cells.join(","));
        if method == "md" {
            series
                .entry(e.clone())
                .or_default()
                .push((density.parse()?, stats));
        }
    }
    for (e, pts) in &series {
        for (k, name) in NAMES.iter().enumerate() {
            let n: Vec<f64> = pts.iter().map(|p| p.0).collect();
            let y: Vec<f64> = pts.iter().map(|p| p.1[k].0).collect();
            let err: Vec<f64> = pts.iter().map(|p| p.1[k].1).collect();
            let fits = [
                statistics::density::extrapolate(&n, &y, &err, statistics::density::N_REF),
                statistics::density::extrapolate_ring(&n, &y, &err, statistics::density::N_REF),
            ];
            if fits[0].is_none() {
                eprintln!("e = {e}: {name}: too few densities to extrapolate");
            }
            for x in fits.into_iter().flatten() {
                eprintln!(
                    "e = {e}: {name:>16}(n -> 0) = {:.6} +- {:.6} ({:?}, slope {:+.4} +- {:.4}, chi2/dof {:.2}, {} densities)",
                    x.x0[0], x.x0[1], x.model, x.c1[0], x.c1[1], x.chi2_dof, x.points
                );
            }
        }
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("fit") {
        return fit(&args[1..]);
    }
    measure(&parse(&args)?)
}
