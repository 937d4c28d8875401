use super::*;
use crate::geometry::PeriodicBox;
use crate::init::{InitConfig, Placement, VelocityLaw, initial_state};
use crate::philox;
use crate::stages::normal::sincos_turns;
use crate::theory::omega_maxwell;

fn gas(n: usize, seed: u64) -> State {
    initial_state(&InitConfig {
        n,
        density: 0.02,
        velocities: VelocityLaw::Gaussian { temperature: 1.0 },
        placement: Placement::Lattice,
        seed,
    })
    .unwrap()
}

/// The batched and the sequential run of a bit-for-bit test agree: states, counters, work
/// counters and rebuilt layouts.
fn assert_same(what: &str, (a, da): (&State, &Dsmc), (b, db): (&State, &Dsmc)) {
    assert_eq!(a, b, "{what}");
    assert_eq!(da.counters, db.counters, "{what}");
    assert_eq!(da.stats, db.stats, "{what}");
    assert_eq!(da.tier_rebuilds, db.tier_rebuilds, "{what}");
}

fn config(e: f64, diffusion: Option<f64>) -> DsmcConfig {
    DsmcConfig {
        physics: crate::collision::Physics::new(e),
        density: 0.02,
        key: 7,
        stream: Stream::Dsmc,
        diffusion,
    }
}

#[test]
fn pick_covers_the_range_and_rejects_exactly_the_biased_words() {
    assert_eq!(pick(0, 10).0, 0);
    assert!(!pick(0, 10).1, "2^32 mod 10 = 6 low words are rejected");
    assert_eq!(pick(u32::MAX, 10).0, 9);
    assert_eq!(pick(1 << 31, 10).0, 5);
    // Over all 2^32 words every index of 0..n would be kept equally often: counted for a small
    // n by the rule's arithmetic, 2^32 mod 3 = 1 word rejected.
    assert_eq!(reject_share(3) * 4_294_967_296.0, 1.0);
    assert!(!pick(0, 3).1 && pick(1, 3).1);
}

/// At e = 1 the gas stays Maxwellian (T fixed exactly up to rounding), so the collision
/// frequency per particle is the Enskog value 4 sqrt(pi) n chi sqrt(T) exactly; the count of
/// collisions is Poisson, so its relative standard error is 1 / sqrt(collisions).
#[test]
fn elastic_collision_frequency_is_enskog_within_poisson_errors() {
    // The tiers (each advance is 2 collisions per particle) and the uniform majorant.
    for tiers_from in [tiers::TIERS_FROM, f64::INFINITY] {
        collision_frequency_check(tiers_from);
    }
}

fn collision_frequency_check(tiers_from: f64) {
    let mut s = gas(4000, 1);
    let t = s.temperature();
    let p0 = s.momentum();
    let mut d = Dsmc::new(config(1.0, None));
    d.tiers_from = tiers_from;
    let omega = omega_maxwell(0.02, t);
    let time = 20.0 / omega;
    for _ in 0..10 {
        d.advance(&mut s, time / 10.0).unwrap();
    }
    let c = s.collisions as f64;
    let measured = s.tau() / time;
    let sigma = omega / c.sqrt();
    assert!(
        (measured - omega).abs() < 4.0 * sigma,
        "tiers from {tiers_from}: omega {measured} against {omega} +- {sigma}"
    );
    assert!(
        (s.temperature() / t - 1.0).abs() < 1e-12,
        "elastic: T changed"
    );
    let p = s.momentum();
    for k in 0..3 {
        assert!((p[k] - p0[k]).abs() < 1e-10, "momentum changed: {p:?}");
    }
    assert_eq!(d.stats.bound_exceeded, 0);
    assert!(d.stats.accepted as f64 == c);
    assert_eq!(
        d.tiers.moves > 0,
        tiers_from.is_finite(),
        "the tiers were (not) taken"
    );
}

/// Free cooling from a Maxwellian: over each short interval h the energy lost is that of
/// Haff's law from the interval's starting T_s, `1.5 N (T_s - T_s / (1 + zeta_M(T_s) h / 2)^2)`,
/// zeta_M = (1 - e^2)/3 omega_M (a Maxwellian's rate, a2 = 0). The loss per collision is
/// (1 - e^2)/4 (n.g)^2, so this checks the kernel's weighting of |g . n_hat| and the restitution
/// rule together. Statistical error from the spread of the 20 intervals' ratios; the a2 the gas
/// develops by tau = 0.5 (toward the HCS's -0.014 at e = 0.8) moves the rate by 3 a2 / 16, at
/// most 3e-3, allowed for.
#[test]
fn energy_loss_rate_is_the_maxwellian_cooling_rate() {
    // The uniform majorant and the tiers (each interval is far too short to take them
    // unforced).
    for tiers_from in [f64::INFINITY, 0.0] {
        energy_loss_rate_check(tiers_from);
    }
}

fn energy_loss_rate_check(tiers_from: f64) {
    let n = 20_000;
    let mut s = gas(n, 2);
    let e = 0.8;
    let mut d = Dsmc::new(config(e, None));
    d.tiers_from = tiers_from;
    let k0 = s.kinetic_energy();
    let intervals = 20;
    let h = 0.5 / omega_maxwell(0.02, s.temperature()) / intervals as f64;
    let mut ratios = Vec::new();
    for _ in 0..intervals {
        let (ts, lost) = (s.temperature(), s.energy_dissipated);
        d.advance(&mut s, h).unwrap();
        let zeta = (1.0 - e * e) / 3.0 * omega_maxwell(0.02, ts);
        let want = 1.5 * n as f64 * (ts - ts / (1.0 + 0.5 * zeta * h).powi(2));
        ratios.push((s.energy_dissipated - lost) / want);
    }
    let m = ratios.iter().sum::<f64>() / intervals as f64;
    let var = ratios.iter().map(|r| (r - m) * (r - m)).sum::<f64>() / (intervals - 1) as f64;
    let se = (var / intervals as f64).sqrt();
    assert!(
        (m - 1.0).abs() < 4.0 * se + 3e-3,
        "tiers from {tiers_from}: loss rate / Haff {m} +- {se}"
    );
    // The energy budget closes: initial = final + dissipated.
    assert!((k0 - s.kinetic_energy() - s.energy_dissipated).abs() < 1e-9 * k0);
}

/// Counters are the whole generator state: an engine rebuilt from them continues bit for bit.
#[test]
fn counters_resume_bit_for_bit() {
    // The uniform majorant, the tiers (forced: each advance is under a collision per
    // particle), the continuum thermostat.
    for (diffusion, tiers_from) in [
        (None, f64::INFINITY),
        (None, 0.0),
        (Some(1e-3), f64::INFINITY),
    ] {
        let mut a = gas(500, 3);
        let mut b = a.clone();
        let mut da = Dsmc::new(config(0.8, diffusion));
        let mut db = Dsmc::new(config(0.8, diffusion));
        (da.tiers_from, db.tiers_from) = (tiers_from, tiers_from);
        for _ in 0..6 {
            da.advance(&mut a, 3.0).unwrap();
        }
        for _ in 0..3 {
            db.advance(&mut b, 3.0).unwrap();
        }
        let mut dc = Dsmc::new(config(0.8, diffusion));
        dc.tiers_from = tiers_from;
        dc.counters = db.counters;
        let mut c = b.clone();
        for _ in 0..3 {
            dc.advance(&mut c, 3.0).unwrap();
        }
        assert_eq!(a, c, "diffusion {diffusion:?}, tiers from {tiers_from}");
        assert!(a.collisions > 100);
    }
}

/// The batched advance (decisions a window at a time, redone where a collision touches their
/// particles or raises the bound) gives the attempt-by-attempt loop's states bit for bit, in a
/// small gas where later attempts often share a particle with a collision, cooling (bound
/// falls) and after a kick that makes one particle the fastest (bound raises).
#[test]
fn batched_advance_is_the_sequential_loop_bit_for_bit() {
    let mut raises = 0;
    for (n, e) in [(40, 0.8), (500, 1.0), (3000, 0.9)] {
        let mut a = gas(n, 5);
        a.vel[n / 2][0] += 3.0;
        let mut b = a.clone();
        let mut da = Dsmc::new(config(e, None));
        let mut db = Dsmc::new(config(e, None));
        db.sequential = true;
        // The uniform majorant (the tiers' test is below).
        (da.tiers_from, db.tiers_from) = (f64::INFINITY, f64::INFINITY);
        // Three collisions per particle a step.
        let h = 3.0 / omega_maxwell(0.02, a.temperature());
        for step in 0..8 {
            da.advance(&mut a, h).unwrap();
            db.advance(&mut b, h).unwrap();
            assert_same(&format!("N {n}, e {e}, step {step}"), (&a, &da), (&b, &db));
        }
        raises += da.stats.bound_raises;
        assert!(
            a.collisions > 5 * n as u64,
            "N {n}: {} collisions",
            a.collisions
        );
    }
    assert!(raises > 0, "no bound raise was tested");
}

/// The closed form of the collision (`scatter`: the change `-(1 + e)/4 dr`, the loss
/// `(1 - e^2)/16 |dr|^2`) is the MD's restitution rule `collision::collide` with the same impact
/// direction, to rounding, over random pairs, words and e; and it conserves momentum, and
/// energy at e = 1.
#[test]
fn closed_form_collision_is_the_restitution_rule() {
    let mut rng = crate::philox::PhiloxRng::new(11, Stream::Test);
    use rand::RngCore;
    let mut f = || crate::philox::centered_uniform(rng.next_u32()) * 6.0;
    for k in 0..2000 {
        let e = [1.0, 0.8, 0.3, 0.0][k % 4];
        let (vi, vj) = ([f(), f(), f()], [f(), f(), f()]);
        let ws = [
            (k as u32).wrapping_mul(2_654_435_761),
            (k as u32) ^ 0x5bd1_e995,
        ];
        let g = crate::geometry::sub(vi, vj);
        let g2 = norm2(g);
        let (mut pair, mut lost) = ([vi, vj], 0.0);
        let s = scatter(&mut pair, 0, 1, g, g2, ws, e, &mut lost);
        let [a, b] = pair;
        // The same impact direction, by the MD's rule.
        let z = 2.0 * philox::centered_uniform(ws[0]);
        let (sn, cs) = sincos_turns(centered_uniform_f32(ws[1]));
        let (sn, cs) = (f64::from(sn), f64::from(cs));
        let rho = (1.0 - z * z).max(0.0).sqrt() / (sn * sn + cs * cs).sqrt();
        let omega = [rho * cs, rho * sn, z];
        let dr: Vec3 = std::array::from_fn(|c| g[c] - g2.sqrt() * omega[c]);
        let (mut ra, mut rb) = (vi, vj);
        let want_lost = crate::collision::collide(&mut ra, &mut rb, dr, e);
        let scale = 1e-13 * (1.0 + g2);
        for c in 0..3 {
            assert!(
                (a[c] - ra[c]).abs() < scale,
                "pair {k}: {a:?} against {ra:?}"
            );
            assert!(
                (b[c] - rb[c]).abs() < scale,
                "pair {k}: {b:?} against {rb:?}"
            );
            assert!((a[c] + b[c] - vi[c] - vj[c]).abs() < 1e-13 * (1.0 + g2));
        }
        assert!(
            (lost - want_lost).abs() < scale,
            "pair {k}: loss {lost} against {want_lost}"
        );
        assert_eq!(s, [norm2(a), norm2(b)]);
        if e == 1.0 {
            let before = norm2(vi) + norm2(vj);
            assert!((s[0] + s[1] - before).abs() < 1e-13 * before);
        }
    }
}

/// The tiers' batched advance (`tiers.rs`: decisions a window at a time, the collided
/// particles put in their tiers at the window's end or before a later attempt of the window
/// that involves them) gives its attempt-by-attempt loop's states, counters and stats bit for
/// bit: small gases where later attempts often share a particle with a collision, cooling and
/// elastic, after a kick that makes one particle the fastest (bound raises), with advances of
/// varied length (some ending inside a batch, some shorter than the tiers' threshold, which
/// take the uniform loop), and with one spare slot per tier, so that the fast tier fills and
/// the layout is rebuilt.
#[test]
fn tiers_are_their_sequential_loop_bit_for_bit() {
    let (mut raises, mut moves, mut rebuilds, mut touches) = (0, 0, 0, 0);
    for (n, e, slack) in [
        (3, 0.8, None),
        (40, 0.8, Some(1)),
        (500, 1.0, None),
        (500, 0.9, Some(1)),
        (3000, 0.9, None),
    ] {
        let mut a = gas(n, 5);
        a.vel[n / 2][0] += 3.0;
        let mut b = a.clone();
        let mut da = Dsmc::new(config(e, None));
        let mut db = Dsmc::new(config(e, None));
        db.sequential = true;
        (da.tier_slack, db.tier_slack) = (slack, slack);
        if n == 500 {
            // The stamps restart within the first advance (a run would take 2^32 attempts).
            da.stamps = super::tiers::SlotStamps::near_overflow();
        }
        let free = 1.0 / omega_maxwell(0.02, a.temperature());
        for step in 0..12 {
            let h = free * [3.0, 0.5, 0.01, 1.7][step % 4];
            let tiered = da.takes_tiers(n, h, da.uniform_per_bound(n), max_speed2(&a.vel));
            da.advance(&mut a, h).unwrap();
            db.advance(&mut b, h).unwrap();
            let what = format!("N {n}, e {e}, slack {slack:?}, step {step}, tiers {tiered}");
            assert_same(&what, (&a, &da), (&b, &db));
        }
        raises += da.stats.bound_raises;
        moves += da.tiers.moves;
        rebuilds += da.tier_rebuilds;
        touches += da.tier_touches;
        // The stamps find exactly the sequential loop's touches (an extra one would flush the
        // tiers early: still exact, but another layout).
        assert_eq!(da.tier_touches, db.tier_touches, "N {n}: touches");
        assert!(
            a.collisions > 3 * n as u64,
            "N {n}: {} collisions",
            a.collisions
        );
    }
    assert!(raises > 20, "{raises} bound raises tested");
    assert!(moves > 1000, "{moves} moves between tiers tested");
    assert!(
        rebuilds > 10,
        "{rebuilds} layouts rebuilt within an advance tested"
    );
    assert!(
        touches > 100,
        "{touches} collisions touched by a later attempt of their window tested"
    );
}

/// The batched continuum path (windows of attempts with distinct particles, cut where a
/// particle repeats, ended where the bound rises) gives the attempt-by-attempt loop's states,
/// counters and stats bit for bit: small gases where repeats within a window are frequent, a
/// weak thermostat (a small margin: collisions of the kicked fast particle raise the bound), a
/// strong one, and a larger gas; then advances started from a bound far below the largest
/// speed (the increments raise it at once and `bound_exceeded` counts).
#[test]
fn batched_continuum_is_the_sequential_loop_bit_for_bit() {
    let (mut raises, mut cuts, mut exceeded, mut resyncs) = (0, 0, 0, 0);
    for (n, e, d_rate) in [
        (3, 0.8, 0.05),
        (40, 0.8, 1e-7),
        (40, 0.9, 0.5),
        (500, 1.0, 1e-6),
        (3000, 0.9, 0.01),
    ] {
        let mut a = gas(n, 6);
        a.vel[n / 2][0] += 3.0;
        let mut b = a.clone();
        let mut da = Dsmc::new(config(e, Some(d_rate)));
        let mut db = Dsmc::new(config(e, Some(d_rate)));
        db.sequential = true;
        let free = 1.0 / omega_maxwell(0.02, a.temperature());
        for step in 0..12 {
            // Advances of varied length, some within one batch.
            let h = free * [3.0, 0.5, 0.01, 1.7][step % 4];
            da.advance(&mut a, h).unwrap();
            db.advance(&mut b, h).unwrap();
            assert_same(
                &format!("N {n}, e {e}, D {d_rate}, step {step}"),
                (&a, &da),
                (&b, &db),
            );
        }
        // Too low a bound: the paths themselves, from a third of the largest speed.
        let per_bound = da.attempt_rate_per_bound(n);
        for step in 0..4 {
            let v_bound = max_speed2(&a.vel).sqrt() / 3.0;
            let t_end = a.time + free;
            for (d, s) in [(&mut da, &mut a), (&mut db, &mut b)] {
                d.touched = vec![s.time; n];
                if d.sequential {
                    d.advance_sequential(s, t_end, per_bound, v_bound);
                } else {
                    d.advance_continuum(s, t_end, per_bound, v_bound, d_rate);
                }
                s.time = t_end;
            }
            let what = format!("N {n}, e {e}, D {d_rate}, low bound {step}");
            assert_same(&what, (&a, &da), (&b, &db));
            assert_eq!(da.touched, db.touched, "{what}");
        }
        raises += da.stats.bound_raises;
        exceeded += da.stats.bound_exceeded;
        cuts += da.cut_windows;
        resyncs += da.resyncs;
        assert_eq!(da.resyncs, db.resyncs);
        assert!(
            a.collisions > 2 * n as u64,
            "N {n}: {} collisions",
            a.collisions
        );
    }
    assert!(raises > 50, "{raises} bound raises tested");
    assert!(cuts > 50, "{cuts} cut windows tested");
    assert!(exceeded > 10, "{exceeded} bound_exceeded attempts tested");
    assert!(
        resyncs > 50,
        "{resyncs} particles brought up to date at a piece's start"
    );
}

/// The continuum thermostat heats at D (1 - 1/N) per component and unit time before any
/// collision matters (e = 1, so collisions conserve energy): T grows by 3 D (1 - 1/N) t / 3.
/// The mean of N Gaussian increments has the standard error of the chi-square sum.
#[test]
fn continuum_thermostat_heats_at_the_kicks_rate() {
    let n = 20_000;
    let d_rate = 0.01;
    let mut s = gas(n, 4);
    let t0 = s.temperature();
    let mut d = Dsmc::new(config(1.0, Some(d_rate)));
    let time = 5.0;
    for _ in 0..5 {
        d.advance(&mut s, time / 5.0).unwrap();
    }
    let gain = s.temperature() - t0;
    let want = d_rate * (1.0 - 1.0 / n as f64) * time;
    // Each component's increment w has <w^2> = D time, and 2 v w + w^2 has variance
    // 4 T D time + 2 (D time)^2; per T (mean of 3N components over 3): sd below.
    let var = 4.0 * s.temperature().max(t0) * d_rate * time + 2.0 * (d_rate * time).powi(2);
    let sd = (var / (3.0 * n as f64)).sqrt();
    assert!(
        (gain - want).abs() < 4.0 * sd,
        "gain {gain} against {want} +- {sd}"
    );
    let p = s.momentum();
    assert!(norm2(p).sqrt() < 1e-9, "the sync removes the COM: {p:?}");
    assert_eq!(d.stats.bound_exceeded, 0);
}

/// The benchmark's advance (N = 1e5, half a mean free time at the study's thermostat) runs in
/// about six pieces; without diffusion, or over no time, in one.
#[test]
fn pieces_follow_the_cost_model() {
    let n = 100_000;
    let d = Dsmc::new(config(0.8, Some(1e-3 / 12.0)));
    let per_bound = d.attempt_rate_per_bound(n);
    let h = 0.5 / omega_maxwell(0.02, 0.02837);
    assert_eq!(pieces::pieces(n, h, per_bound, 1e-3 / 12.0), 6);
    assert_eq!(pieces::pieces(n, h, per_bound, 0.0), 1);
    assert_eq!(pieces::pieces(n, 0.0, per_bound, 1e-3 / 12.0), 1);
}

#[test]
fn a_non_finite_velocity_is_an_error() {
    let mut s = State::new(
        PeriodicBox::new(10.0),
        vec![[0.0; 3]; 3],
        vec![[0.0; 3], [f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0]],
    );
    let mut d = Dsmc::new(config(0.8, None));
    assert!(d.advance(&mut s, 1.0).is_err());
}

/// The AVX2 decode (`words_avx2.rs`) gives the portable loops' batch bit for bit: waiting
/// times, acceptance uniforms, pairs (with the null attempts of small N, where the exact-share
/// rule rejects often) and the Wiener normals, over many batches.
#[test]
fn avx2_decode_is_the_portable_decode_bit_for_bit() {
    if !crate::stages::kick::uses_avx2() {
        return;
    }
    for (n, diffusion) in [
        (2, None),
        (3, Some(0.1)),
        (1000, None),
        (100_003, Some(0.01)),
    ] {
        let vel = vec![[0.0; 3]; n];
        let c = config(0.8, diffusion);
        let (mut a, mut p) = (Box::new(Batch::EMPTY), Box::new(Batch::EMPTY));
        for batch in [0, 1, 2, 63, 64, 1 << 20, u64::MAX / 64] {
            let rule = PairRule::uniform(n);
            words::decode_with(&c, batch, &vel, rule, &mut a, true);
            words::decode_with(&c, batch, &vel, rule, &mut p, false);
            let bits = |x: &[f64; 64]| x.map(f64::to_bits);
            assert_eq!(
                bits(&a.wait),
                bits(&p.wait),
                "n = {n}, batch {batch}: waits"
            );
            assert_eq!(
                bits(&a.accept),
                bits(&p.accept),
                "n = {n}, batch {batch}: accepts"
            );
            assert_eq!(a.pi, p.pi, "n = {n}, batch {batch}: i");
            assert_eq!(a.pj, p.pj, "n = {n}, batch {batch}: j");
            let nb = |x: &Batch| x.noise.map(|q| q.map(|v| v.map(f32::to_bits)));
            assert_eq!(nb(&a), nb(&p), "n = {n}, batch {batch}: normals");
        }
    }
}

/// The AVX2 pair rule is [`pick`] lane by lane, null attempts included: over N where the
/// exact-share rule rejects about half the words (N just above 2^31) and small N, on words that
/// include the edges 0 and 2^64 - 1.
#[test]
fn avx2_pairs_are_pick_lane_by_lane() {
    if !crate::stages::kick::uses_avx2() {
        return;
    }
    let mut r = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        r ^= r << 13;
        r ^= r >> 7;
        r ^= r << 17;
        r
    };
    for n in [
        2usize,
        3,
        10,
        100_000,
        (1 << 31) + 12_345,
        u32::MAX as usize,
    ] {
        let mut xi: Vec<u64> = (0..64).map(|_| next()).collect();
        let mut xj: Vec<u64> = (0..64).map(|_| next()).collect();
        (xi[0], xj[0], xi[1], xj[1]) = (0, 0, u64::MAX, u64::MAX);
        // The uniform rule, and the tiers' with the fast slots from a third of the range
        // (where it fits below 2^32).
        let tiered = (n < 1 << 31).then(|| PairRule {
            n_i: n + n / 3 * 2 - n / 3,
            split: n - n / 3,
            n_j: n - 1,
            timed: false,
        });
        for rule in [Some(PairRule::uniform(n)), tiered].into_iter().flatten() {
            let (mut pi, mut pj) = ([0u32; 64], [0u32; 64]);
            // SAFETY: the processor has AVX2 (checked above).
            unsafe { super::words_avx2::pairs(&xi, &xj, rule, &mut pi, &mut pj) };
            let mut nulls = 0;
            for k in 0..64 {
                let (i, ok_i) = pick(xi[k] as u32, rule.n_i);
                let i = rule.slot(i);
                let (j, ok_j) = pick((xj[k] >> 32) as u32, rule.n_j);
                let j = j + usize::from(j >= i);
                let want = if ok_i & ok_j {
                    (i as u32, j as u32)
                } else {
                    (u32::MAX, u32::MAX)
                };
                assert!(want.0 == u32::MAX || want.0 < n as u32 && want.1 < n as u32);
                assert_eq!((pi[k], pj[k]), want, "{rule:?}, attempt {k}");
                nulls += usize::from(!(ok_i & ok_j));
            }
            if n == (1 << 31) + 12_345 {
                assert!(
                    nulls > 10,
                    "n = {n}: about half the attempts are null, got {nulls}"
                );
            }
        }
    }
}
