//! The CPU's fused thermostat step: the same bits for any slot order and thread count, and the
//! same as the separate stages.

use super::*;
use crate::stages::test_util::{bits, permutation, shuffled_ids, velocities};

fn state(n: usize) -> (Vec<Vec3>, Vec<u32>) {
    (velocities(n, 31, 0.02), shuffled_ids(n, 31))
}

fn params(step: u64, noise: NoiseLaw) -> KickParams {
    KickParams {
        seed: 77,
        step,
        amplitude: KickParams::amplitude_for(1e-3, 0.04),
        noise,
    }
}

#[test]
fn step_is_independent_of_slot_order_and_threads() {
    for noise in [NoiseLaw::Uniform, NoiseLaw::Gaussian, NoiseLaw::Matched] {
        let n = 50_003;
        let (v0, ids) = state(n);
        let perm = permutation(n, 32);
        let mut one = CpuStages::new(Some(1)).unwrap();
        let mut two = CpuStages::new(Some(2)).unwrap();
        let (mut a, mut b): (Vec<Vec3>, Vec<Vec3>) =
            (v0.clone(), perm.iter().map(|&i| v0[i]).collect());
        let bids: Vec<u32> = perm.iter().map(|&i| ids[i]).collect();
        for step in 0..3 {
            let p = params(step, noise);
            let ma = one.step(&mut a, &ids, Some(&p), true).unwrap().unwrap();
            let mb = two.step(&mut b, &bids, Some(&p), true).unwrap().unwrap();
            assert_eq!(ma.sum_v2k.map(f64::to_bits), mb.sum_v2k.map(f64::to_bits));
        }
        let a_perm: Vec<Vec3> = perm.iter().map(|&i| a[i]).collect();
        assert_eq!(
            bits(&a_perm),
            bits(&b),
            "{noise:?}: velocities after 3 steps"
        );
        // The fused step is the separate stages (kick, then reset) bit for bit.
        let mut c = v0.clone();
        for step in 0..3 {
            let p = params(step, noise);
            one.moments(&c).unwrap();
            one.kick(&mut c, &ids, &p).unwrap();
            one.remove_com(&mut c).unwrap();
        }
        assert_eq!(bits(&c), bits(&a), "{noise:?}: fused against separate");
    }
}

#[test]
fn step_without_kick_only_measures() {
    let (v0, ids) = state(1000);
    let mut s = CpuStages::new(Some(1)).unwrap();
    let mut v = v0.clone();
    let m = s.step(&mut v, &ids, None, true).unwrap().unwrap();
    assert_eq!(v, v0);
    assert_eq!(m, moments::moments(&v0).unwrap());
    assert!(s.step(&mut v, &ids, None, false).unwrap().is_none());
    assert!(
        s.step(
            &mut v,
            &ids[1..],
            Some(&params(0, NoiseLaw::Uniform)),
            false
        )
        .is_err()
    );
}
