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
//! that these two imply through the energy balance, `(rate R_1)^(-2/3) - 1`, and the
//! snapshots' a2.
//! `method=dsmc` runs the same with the DSMC, which is chaotic by construction: the control.

use granular::chaos::{ChaosTally, pair_averages, power_sums};
use granular::dsmc::{Dsmc, DsmcConfig};
use granular::dynamics::Dynamics;
use granular::engine::{Engine, EngineConfig, Physics};
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::philox::Stream;
use granular::stages::{CpuStages, KickParams, NoiseLaw, Stages};
use granular::theory;
use rand::SeedableRng;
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

fn parse() -> Result<Opts, String> {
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
    for arg in std::env::args().skip(1) {
        let (k, v) = arg
            .split_once('=')
            .ok_or(format!("`{arg}`: arguments are key=value"))?;
        let bad = || format!("`{arg}`: not a number");
        match k {
            "method" => o.dsmc = v == "dsmc",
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

/// One seed's tally and the mean a2 of its snapshots (each advance's start and end).
fn run_seed(
    o: &Opts,
    seed: u64,
) -> Result<(ChaosTally, f64), Box<dyn std::error::Error + Send + Sync>> {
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
    let physics = Physics::new(o.e);
    let mut dynamics: Box<dyn Dynamics> = if o.dsmc {
        Box::new(Dsmc::new(DsmcConfig {
            physics,
            density: o.density,
            key: seed,
            stream: Stream::Dsmc,
            diffusion: None,
        }))
    } else {
        Box::new(Engine::new(EngineConfig {
            physics,
            ..EngineConfig::default()
        }))
    };
    let mut stages = CpuStages::new(Some(1))?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let volume = o.n as f64 / o.density;
    let rate_factor = std::f64::consts::PI
        * theory::chi_carnahan_starling(o.density)
        * (o.n as f64)
        * (o.n as f64 - 1.0)
        / (2.0 * volume);
    let (mut tally, mut a2_sum, mut a2_count) = (ChaosTally::default(), 0.0, 0.0);
    let a2_of = |p: &[f64; 3]| 0.6 * p[1] * o.n as f64 / (p[0] * p[0]) - 1.0;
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
        let measuring = tau_of(dynamics.counters().collisions) >= o.settle;
        let before = measuring.then(|| {
            (
                power_sums(&s.vel),
                pair_averages(&s.vel, o.e, o.pairs, &mut rng),
            )
        });
        let c0 = dynamics.counters().collisions;
        dynamics.advance(&mut s, dt)?;
        if let Some((p0, start)) = before {
            let p1 = power_sums(&s.vel);
            let stop = pair_averages(&s.vel, o.e, o.pairs, &mut rng);
            let observed = std::array::from_fn(|k| p1[k] - p0[k]);
            let collisions = dynamics.counters().collisions - c0;
            tally.add(&start, &stop, observed, collisions, rate_factor, dt);
            a2_sum += a2_of(&p0) + a2_of(&p1);
            a2_count += 2.0;
        }
    }
    Ok((tally, a2_sum / a2_count))
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    let v = x.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (x.len() as f64 - 1.0).max(1.0);
    (m, (v / x.len() as f64).sqrt())
}

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let o = parse()?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(o.threads)
        .build_global()?;
    eprintln!("{o:?}");
    let runs: Vec<_> = (o.first..o.first + o.seeds)
        .into_par_iter()
        .map(|seed| run_seed(&o, seed).map(|r| (seed, r)))
        .collect::<Result<_, _>>()?;
    println!("seed,R1,R2,R3,rate_over_enskog,t_rel_from_collisions,a2,collisions");
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 6];
    for (seed, (tally, a2)) in &runs {
        let (r, rate) = tally.ratios();
        // The energy balance heating = rate x loss per collision, with T^(3/2) in the loss
        // rate: the collisions' own deviation from Enskog's shifts T_ss by this much.
        let t_rel = (rate * r[0]).powf(-2.0 / 3.0) - 1.0;
        let row = [r[0], r[1], r[2], rate, t_rel, *a2];
        println!(
            "{seed},{},{:.0}",
            row.map(|x| format!("{x:.6}")).join(","),
            tally.collisions
        );
        for (c, x) in cols.iter_mut().zip(row) {
            c.push(x);
        }
    }
    let names = ["R1", "R2", "R3", "rate/Enskog", "T_ss/T_Enskog - 1", "a2"];
    for (name, c) in names.iter().zip(&cols) {
        let (m, se) = mean_se(c);
        eprintln!("{name:>18} = {m:.6} +- {se:.6}");
    }
    eprintln!(
        "{:>18} = {:.6} (the hierarchy, K = 8)",
        "a2 of Boltzmann",
        theory::white_noise_sonine(o.e)[0]
    );
    Ok(())
}
