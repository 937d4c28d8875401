//! `granular bench engine --versus KEY=VALUE`: one engine parameter against another, side by
//! side in one run.
//!
//! Two engines, the second with the parameter changed, advance two copies of the same start,
//! taking turns call by call (elastic) or step by step (kicked), the order swapped every round,
//! so that the slow drifts of a shared machine (other tenants, clocks) hit both alike. Timing
//! one build after another on such a machine mixes those drifts into the ratio (runs of the
//! same build differ by 10-40% on the Intel development machine); taking turns leaves them in
//! the spread of the rounds' ratios, which the row reports. Both engines are exact, so both runs give the same
//! collisions (the row says so): a parameter changes the cost, never the physics.
//!
//! The costs themselves are above a lone run's: at every turn each engine finds its data
//! evicted from the caches by the other's (kicked at N = 1e5 on the Intel development
//! machine: 117-120 ns per particle-step with `--kick-dt 1.0 --work 3e7 --versus max-skin=1`,
//! 76-90 alone with `--kick-dt 1.0 --work 1e7`). The ratio is what the comparison measures;
//! `granular bench engine` without `--versus` measures the cost.

use std::time::Instant;

use super::{
    BenchMode, CostUnit, ELASTIC_WARM_UP, EngineBenchOptions, KICKED_WARM_UP_STEPS, Thermostat,
    Versus, VersusRow, elastic_chunk, elastic_setup, engine, kicked_setup, kicked_steps,
};
use crate::dynamics::Dynamics;
use crate::engine::SyncTuning;
use crate::state::State;
use crate::theory::omega_maxwell;

/// Calls per elastic-mode chunk: short turns, so that a drift of the machine's speed falls on
/// both engines (a turn at N = 1e5 is ~0.1 s).
const TURNS_PER_CHUNK: f64 = 8.0;

impl Versus {
    /// The second engine's options and synchronised tuning.
    fn apply(&self, opts: &mut EngineBenchOptions, tuning: &mut SyncTuning) {
        match *self {
            Self::CellWidth(w) => opts.cell_width = Some(w),
            Self::Reach(r) => opts.reach = Some(r),
            Self::MinCellWidth(w) => tuning.min_cell_width = w,
            Self::MaxSkin(d) => tuning.max_skin = d,
            Self::Regime(r) => tuning.regime = r,
        }
    }
}

/// Time one turn of `advance`, in seconds.
fn timed(advance: impl FnOnce()) -> f64 {
    let t = Instant::now();
    advance();
    t.elapsed().as_secs_f64()
}

/// Median and quartiles of `r`.
fn quartiles(mut r: Vec<f64>) -> (f64, [f64; 2]) {
    r.sort_by(f64::total_cmp);
    let at = |q: usize| r[(q * (r.len() - 1)) / 4];
    (at(2), [at(1), at(3)])
}

/// Run the comparison of `opts`' engine with the one `versus` changes (checked by
/// [`Versus::check`] first).
pub fn run_versus(opts: &EngineBenchOptions, versus: Versus) -> VersusRow {
    let (s, config, tuning, turns) = match opts.kick_dt {
        None => {
            let (s, config, tuning) = elastic_setup(opts);
            (s, config, tuning, elastic_turns(opts))
        }
        Some(dt) => {
            let (s, config, tuning, amplitude) = kicked_setup(opts, dt);
            (s, config, tuning, kicked_turns(opts, dt, amplitude))
        }
    };
    let (mut opts_b, mut tuning_b) = (opts.clone(), tuning.clone());
    versus.apply(&mut opts_b, &mut tuning_b);
    let mut a = (engine(opts, config.clone(), tuning), s.clone());
    let mut b = (engine(&opts_b, config, tuning_b), s);
    let c0 = a.1.collisions;
    let (ta, tb, rounds, t_stages) = turns.run(&mut a, &mut b);
    let (ca, cb) = (a.1.collisions - c0, b.1.collisions - c0);
    let (unit, scale_a, scale_b) = match opts.kick_dt {
        None => (CostUnit::UsPerCollision, 1e6 / ca as f64, 1e6 / cb as f64),
        Some(_) => {
            let ps = (rounds.len() * opts.n) as f64;
            (CostUnit::NsPerParticleStep, 1e9 / ps, 1e9 / ps)
        }
    };
    let (median, q) = quartiles(rounds.iter().map(|&(x, y)| y / x).collect());
    VersusRow {
        n: opts.n,
        mode: if opts.kick_dt.is_some() {
            BenchMode::Kicked
        } else {
            BenchMode::Elastic
        },
        engine: opts.engine,
        threads: opts.threads,
        versus,
        unit,
        cost: ta * scale_a,
        versus_cost: tb * scale_b,
        ratio: (tb * scale_b) / (ta * scale_a),
        round_ratio_median: median,
        round_ratio_quartiles: q,
        stages_ns_per_particle_step: opts
            .kick_dt
            .map(|_| t_stages * 1e9 / (rounds.len() * opts.n) as f64),
        regime: a.0.counters().last_regime,
        versus_regime: b.0.counters().last_regime,
        rounds: rounds.len(),
        collisions: ca,
        versus_collisions: cb,
    }
}

/// How the two engines take turns.
enum Turns {
    /// Calls of `h` until the first engine has done `work` collisions.
    Elastic { h: f64, work: u64 },
    /// Kicked steps of `dt`, the same kicks on both copies.
    Kicked {
        dt: f64,
        amplitude: f64,
        seed: u64,
        steps: u64,
    },
}

fn elastic_turns(opts: &EngineBenchOptions) -> Turns {
    let chunk = elastic_chunk(opts.engine) / omega_maxwell(opts.density, 1.0);
    Turns::Elastic {
        h: chunk / TURNS_PER_CHUNK,
        work: opts.work as u64,
    }
}

fn kicked_turns(opts: &EngineBenchOptions, dt: f64, amplitude: f64) -> Turns {
    Turns::Kicked {
        dt,
        amplitude,
        seed: opts.seed,
        steps: kicked_steps(opts),
    }
}

type Run = (Box<dyn Dynamics>, State);

impl Turns {
    /// Warm both up, then take turns; returns both engines' total times and each round's
    /// costs (elastic: seconds per collision; kicked: seconds).
    /// Also the kicked mode's stage time per copy (seconds; 0 elastic).
    fn run(&self, a: &mut Run, b: &mut Run) -> (f64, f64, Vec<(f64, f64)>, f64) {
        let (mut ta, mut tb, mut rounds, mut t_stages) = (0.0, 0.0, Vec::new(), 0.0);
        match *self {
            Turns::Elastic { h, work } => {
                for (e, s) in [&mut *a, &mut *b] {
                    e.advance(s, ELASTIC_WARM_UP).expect("warm-up");
                }
                let c0 = a.1.collisions;
                while a.1.collisions - c0 < work {
                    let (ca, cb) = (a.1.collisions, b.1.collisions);
                    let (x, y) = turn(rounds.len(), a, b, |(e, s)| {
                        e.advance(s, h).expect("elastic run")
                    });
                    let (da, db) = ((a.1.collisions - ca) as f64, (b.1.collisions - cb) as f64);
                    (ta, tb) = (ta + x, tb + y);
                    rounds.push((x / da.max(1.0), y / db.max(1.0)));
                }
            }
            Turns::Kicked {
                dt,
                amplitude,
                seed,
                steps,
            } => {
                let warm = KICKED_WARM_UP_STEPS;
                let mut thermostat = Thermostat::new(seed, amplitude);
                for step in 0..warm + steps {
                    // The copies are one state in two slot orders: the same COM shift (an
                    // order-independent sum), which each engine subtracts as it reads.
                    let mut shift = [0.0; 3];
                    let k = timed(|| {
                        for (_, s) in [&mut *a, &mut *b] {
                            shift = thermostat.kick(s, step);
                        }
                    });
                    let (x, y) = turn(step as usize, a, b, |(e, s)| {
                        e.advance_shifted(s, dt, shift).expect("kicked run")
                    });
                    if step >= warm {
                        (ta, tb) = (ta + x, tb + y);
                        rounds.push((x, y));
                        t_stages += 0.5 * k;
                    }
                }
            }
        }
        (ta, tb, rounds, t_stages)
    }
}

/// One round: both engines' turns, the first one first in even rounds; their times.
fn turn(round: usize, a: &mut Run, b: &mut Run, go: impl Fn(&mut Run)) -> (f64, f64) {
    if round.is_multiple_of(2) {
        let x = timed(|| go(a));
        (x, timed(|| go(b)))
    } else {
        let y = timed(|| go(b));
        (timed(|| go(a)), y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::engine_bench::{EngineKind, KEYS};

    fn opts(engine: EngineKind, kick_dt: Option<f64>, work: f64) -> EngineBenchOptions {
        EngineBenchOptions {
            kick_dt,
            work,
            seed: 3,
            ..EngineBenchOptions::new(3000, engine)
        }
    }

    #[test]
    fn keys_parse_and_bad_ones_say_why() {
        assert_eq!("cell-width=6".parse(), Ok(Versus::CellWidth(6.0)));
        assert_eq!("max-skin=0.5".parse(), Ok(Versus::MaxSkin(0.5)));
        for key in [
            "cell-width=6",
            "reach=2.5",
            "min-cell-width=3",
            "max-skin=0.75",
        ] {
            assert_eq!(key.parse::<Versus>().unwrap().to_string(), key);
        }
        assert_eq!(
            "width=6".parse::<Versus>(),
            Err(format!("`width=6`: unknown key `width`; keys: {KEYS}"))
        );
        assert_eq!(
            "reach".parse::<Versus>(),
            Err(format!(
                "`reach` is not KEY=VALUE (e.g. cell-width=6); keys: {KEYS}"
            ))
        );
        assert_eq!(
            "cell-width=0.5".parse::<Versus>(),
            Err("`cell-width=0.5`: cell-width must be a finite number above 1".to_string())
        );
        assert_eq!(
            "reach=x".parse::<Versus>(),
            Err("`reach=x`: the value `x` is not a number".to_string())
        );
        assert_eq!(
            Versus::Reach(2.0).check(EngineKind::Synced),
            Err(format!(
                "--versus reach is not a parameter of the Synced engine; keys: {KEYS}"
            ))
        );
    }

    #[test]
    fn each_key_changes_its_own_parameter() {
        let base = opts(EngineKind::Swept, None, 1.0);
        let SyncTuning {
            min_cell_width: m0,
            max_skin: d0,
            ..
        } = SyncTuning::default();
        for (v, w, r, m, d) in [
            (Versus::CellWidth(9.0), Some(9.0), None, m0, d0),
            (Versus::Reach(3.0), None, Some(3.0), m0, d0),
            (Versus::MinCellWidth(3.0), None, None, 3.0, d0),
            (Versus::MaxSkin(0.5), None, None, m0, 0.5),
        ] {
            let (mut o, mut c) = (base.clone(), SyncTuning::default());
            v.apply(&mut o, &mut c);
            assert_eq!((o.cell_width, o.reach), (w, r), "{v:?}");
            assert_eq!((c.min_cell_width, c.max_skin), (m, d), "{v:?}");
        }
    }

    /// Both engines are exact: other columns give the same collisions (elastic), other
    /// minimum column sides the same collisions (kicked).
    #[test]
    fn a_parameter_changes_the_cost_never_the_collisions() {
        let row = run_versus(&opts(EngineKind::Swept, None, 3e4), Versus::CellWidth(9.0));
        assert!(row.collisions >= 30_000, "{row:?}");
        assert_eq!(row.collisions, row.versus_collisions, "{row:?}");
        assert!(row.cost > 0.0 && row.versus_cost > 0.0 && row.ratio.is_finite());
        let q = row.round_ratio_quartiles;
        assert!(q[0] <= row.round_ratio_median && row.round_ratio_median <= q[1]);
        let row = run_versus(
            &opts(EngineKind::Synced, Some(1.0), 3e4),
            Versus::MinCellWidth(3.0),
        );
        assert_eq!(row.rounds, 10);
        assert!(row.collisions > 0, "{row:?}");
        assert_eq!(row.collisions, row.versus_collisions, "{row:?}");
    }
}
