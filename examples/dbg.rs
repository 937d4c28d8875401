use granular::engine::{Engine, EngineConfig};
use granular::init::*;
use granular::reference::ReferenceEngine;
fn main() {
    let n = 128;
    let cfg = InitConfig {
        n,
        density: 0.02,
        velocities: VelocityLaw::Gaussian { temperature: 1.0 },
        placement: Placement::Random,
        seed: 3,
    };
    let s0 = initial_state(&cfg).unwrap();
    println!("init minsep {}", s0.min_pair_distance());
    let h: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.5);
    let mut a = s0.clone();
    let mut b = s0.clone();
    let mut fe = Engine::new(EngineConfig {
        record_collisions: true,
        ..Default::default()
    });
    let mut re = ReferenceEngine::new(1.0);
    for step in 0..200 {
        fe.advance(&mut a, h).unwrap();
        re.advance(&mut b, h);
        let m = a.min_pair_distance();
        if fe.log.len() != re.log.len() || m < 0.999999 {
            println!(
                "step {step} fast {} ref {} minsep {m} refminsep {}",
                fe.log.len(),
                re.log.len(),
                b.min_pair_distance()
            );
            for k in 0..fe.log.len().max(re.log.len()) {
                let x = fe.log.get(k);
                let y = re.log.get(k);
                if x != y {
                    println!("{k}: {:?} {:?}", x, y);
                }
                if k > 5 + fe.log.len().min(re.log.len()) {
                    break;
                }
            }
            break;
        }
    }
    println!("{} collisions, equal={}", fe.log.len(), fe.log == re.log);
}
