//! The molecular-chaos probe (`granular::chaos`) where chaos holds exactly: the DSMC samples
//! the Boltzmann kernel by construction, and an MD whose positions are drawn independently of
//! its velocities collides chaotically until its collisions have built correlations. Both
//! start from Maxwellian velocities at T = 1/3 and cool freely (no kicks): every ratio of
//! observed to predicted change must be 1 within 4 standard errors over the seeds. (A start
//! far from the Maxwellian, uniform in a cube, makes a poor test of R_3: its collisions then
//! grow the tail as they cool, and S_3's mean change per collision nearly vanishes.)

use granular::chaos::Probe;
use granular::init::{InitConfig, Placement, VelocityLaw, initial_state};
use granular::run::protocol;
use granular::scene::{Method, Scene};

/// R_1, R_2, R_3 and the rate over Enskog's, one row per seed.
fn ratios(dsmc: bool, n: usize, density: f64, steps: usize, h: f64, seeds: u64) -> Vec<[f64; 4]> {
    (1..=seeds)
        .map(|seed| {
            let mut s = initial_state(&InitConfig {
                n,
                density,
                velocities: VelocityLaw::Gaussian {
                    temperature: 1.0 / 3.0,
                },
                placement: Placement::Random,
                seed,
            })
            .unwrap();
            // The program's own dynamics for an unheated task of such a scene.
            let mut scene = Scene::preset("quick").unwrap();
            scene.method = if dsmc { Method::Dsmc } else { Method::Md };
            scene.system.density = density;
            let mut dynamics = protocol::dynamics(&scene, false, 0.8, seed, false);
            let mut probe = Probe::new(0.8, density, n, n, seed);
            for _ in 0..steps {
                probe.advance(dynamics.as_mut(), &mut s, h).unwrap();
            }
            let (r, rate) = probe.tally.ratios();
            [r[0], r[1], r[2], rate]
        })
        .collect()
}

fn assert_all_one(rows: &[[f64; 4]], what: &str) {
    let m = rows.len() as f64;
    for (k, name) in ["R1", "R2", "R3", "rate / Enskog"].iter().enumerate() {
        let mean = rows.iter().map(|r| r[k]).sum::<f64>() / m;
        let var = rows.iter().map(|r| (r[k] - mean).powi(2)).sum::<f64>() / (m - 1.0);
        let se = (var / m).sqrt();
        assert!(
            (mean - 1.0).abs() < 4.0 * se,
            "{what}: {name} = {mean} +- {se}, not 1"
        );
        // The test must be able to see a kernel off by a few percent.
        assert!(se < 0.03, "{what}: {name}'s error {se} too large to test");
    }
}

/// The DSMC is chaotic by construction: a wrong pair average, weight or trapezoid shows here.
#[test]
fn the_dsmc_is_chaotic() {
    // T = 1/3, so omega = 4 sqrt(pi) n chi sqrt(T) = 0.084 and h = 0.5 collides about 4% of
    // the particles an advance (the distribution relaxes within a few collisions per particle,
    // so the trapezoid's error stays far below the noise); 40 advances, 1.7 collisions each.
    let rows = ratios(true, 20_000, 0.02, 40, 0.5, 12);
    assert_all_one(&rows, "DSMC");
}

/// MD at the start: random positions, independent of the velocities, so the first collisions
/// sample the Boltzmann kernel (the collision rate is then Enskog's with the placement's own
/// contact value, within the errors at n = 0.01).
#[test]
fn md_collides_chaotically_before_correlations_build() {
    // omega = 0.041 at n = 0.01: twenty advances of 0.25 make 0.2 collisions per particle.
    let rows = ratios(false, 20_000, 0.01, 20, 0.25, 16);
    assert_all_one(&rows, "MD");
}
