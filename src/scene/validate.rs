//! The scene's range checks: every field in file order, each error naming the field, its
//! value and what is allowed ([`SceneError::Range`]).

use super::*;

impl Scene {
    /// Range checks of every field, in file order.
    pub fn validate(&self) -> Result<(), SceneError> {
        let range = |field: &'static str, value: String, allowed: &str| {
            Err(SceneError::Range {
                field,
                value,
                allowed: allowed.to_string(),
            })
        };
        if self.version != SCENE_VERSION {
            return range(
                "version",
                self.version.to_string(),
                "this build reads version 1",
            );
        }
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            return range(
                "name",
                format!("{:?}", self.name),
                "letters, digits, '-', '_' and '.' only, not empty",
            );
        }
        let s = &self.system;
        if s.n < 2 || s.n > 50_000_000 {
            return range("system.n", s.n.to_string(), "2 to 50000000 particles");
        }
        let phi = crate::init::packing_fraction(s.density);
        if !(s.density > 0.0 && phi < 0.74) {
            return range(
                "system.density",
                s.density.to_string(),
                "above 0 and below close packing (1.414, packing fraction 0.7405)",
            );
        }
        if s.placement == PlacementKind::Random && phi > 0.3 {
            return range(
                "system.density",
                s.density.to_string(),
                "at most 0.573 (packing fraction 0.3) for placement = \"random\"; use placement = \"lattice\" for denser gases",
            );
        }
        let length = (s.n as f64 / s.density).cbrt();
        if length <= 4.0 {
            return range(
                "system.n",
                s.n.to_string(),
                &format!(
                    "the box side L = (n/density)^(1/3) = {length:.3} must exceed 4 diameters; raise system.n or lower system.density"
                ),
            );
        }
        if !(self.initial.scale > 0.0 && self.initial.scale.is_finite()) {
            return range(
                "initial.scale",
                self.initial.scale.to_string(),
                "a positive finite number",
            );
        }
        if !(self.relaxation.tau >= 0.0 && self.relaxation.tau <= 1e6) {
            return range(
                "relaxation.tau",
                self.relaxation.tau.to_string(),
                "0 to 1e6 collisions per particle",
            );
        }
        let r = &self.run;
        if r.restitution.is_empty() || r.restitution.len() > 16 {
            return range(
                "run.restitution",
                format!("{:?}", r.restitution),
                "a list of 1 to 16 values",
            );
        }
        for e in &r.restitution {
            if !(*e > 0.0 && *e <= 1.0) {
                return range("run.restitution", e.to_string(), "each in (0, 1]");
            }
        }
        let mut sorted = r.restitution.clone();
        sorted.sort_by(f64::total_cmp);
        sorted.dedup();
        if sorted.len() != r.restitution.len() {
            return range(
                "run.restitution",
                format!("{:?}", r.restitution),
                "distinct values",
            );
        }
        if !(r.tau > 0.0 && r.tau <= 1e7) {
            return range(
                "run.tau",
                r.tau.to_string(),
                "above 0, at most 1e7 collisions per particle",
            );
        }
        let t = &self.thermostat;
        if t.kind == ThermostatKind::WhiteNoise {
            if !(t.r > 0.0 && t.r.is_finite()) {
                return range(
                    "thermostat.r",
                    t.r.to_string(),
                    "a positive finite noise strength (study: 0.001)",
                );
            }
            if !(t.dt >= 0.0 && t.dt.is_finite()) {
                return range(
                    "thermostat.dt",
                    t.dt.to_string(),
                    "a positive finite kick interval (default 1.0)",
                );
            }
            if t.dt == 0.0 && self.method == Method::Md {
                return range(
                    "thermostat.dt",
                    t.dt.to_string(),
                    "a positive finite kick interval for method = \"md\" (the molecular dynamics kicks at discrete steps); 0, the continuum limit, needs method = \"dsmc\"",
                );
            }
        }
        let sm = &self.sampling;
        if !(sm.interval_tau > 0.0 && sm.interval_tau <= r.tau) {
            return range(
                "sampling.interval_tau",
                sm.interval_tau.to_string(),
                "above 0 and at most run.tau",
            );
        }
        if !(sm.steady_from_tau >= 0.0 && sm.steady_from_tau < r.tau) {
            return range(
                "sampling.steady_from_tau",
                sm.steady_from_tau.to_string(),
                "0 or more and below run.tau",
            );
        }
        if !(4..=10_000).contains(&sm.histogram_bins) {
            return range(
                "sampling.histogram_bins",
                sm.histogram_bins.to_string(),
                "4 to 10000 bins",
            );
        }
        if !(sm.histogram_range > 0.0 && sm.histogram_range <= 50.0) {
            return range(
                "sampling.histogram_range",
                sm.histogram_range.to_string(),
                "above 0, at most 50 (units of sqrt(T))",
            );
        }
        if sm.vdf_at_tau.len() > 32 {
            return range(
                "sampling.vdf_at_tau",
                format!("{:?}", sm.vdf_at_tau),
                "at most 32 values",
            );
        }
        for t in &sm.vdf_at_tau {
            if !(*t >= 0.0 && *t <= r.tau) {
                return range(
                    "sampling.vdf_at_tau",
                    t.to_string(),
                    "each between 0 and run.tau",
                );
            }
        }
        if sm.snapshot_at_tau.len() > 32 {
            return range(
                "sampling.snapshot_at_tau",
                format!("{:?}", sm.snapshot_at_tau),
                "at most 32 values",
            );
        }
        for t in &sm.snapshot_at_tau {
            if !(*t >= 0.0 && *t <= r.tau) {
                return range(
                    "sampling.snapshot_at_tau",
                    t.to_string(),
                    "each between 0 and run.tau",
                );
            }
        }
        let mut taus = sm.snapshot_at_tau.clone();
        taus.sort_by(f64::total_cmp);
        taus.dedup();
        if taus.len() != sm.snapshot_at_tau.len() {
            return range(
                "sampling.snapshot_at_tau",
                format!("{:?}", sm.snapshot_at_tau),
                "distinct values (one file each)",
            );
        }
        if !(1..=100_000).contains(&self.seeds.count) {
            return range(
                "seeds.count",
                self.seeds.count.to_string(),
                "1 to 100000 seeds",
            );
        }
        if self.seeds.first.checked_add(self.seeds.count).is_none() {
            return range(
                "seeds.first",
                self.seeds.first.to_string(),
                "small enough that first + count fits in 64 bits",
            );
        }
        let x = &self.execution;
        if x.threads > 1024 {
            return range(
                "execution.threads",
                x.threads.to_string(),
                "0 (all cores) to 1024",
            );
        }
        if !(x.checkpoint_interval_s > 0.0 && x.checkpoint_interval_s.is_finite()) {
            return range(
                "execution.checkpoint_interval_s",
                x.checkpoint_interval_s.to_string(),
                "a positive number of seconds",
            );
        }
        Ok(())
    }
}
