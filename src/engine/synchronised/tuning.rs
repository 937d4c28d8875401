//! The synchronised engine's own tuning: its substeps' skin and column grid, and its regime.

use super::Regime;

/// How the synchronised [`Engine`](super::Engine) cuts a call into substeps, and which regime
/// advances it (the physics is the [`EngineConfig`](crate::engine::EngineConfig)'s).
#[derive(Clone, Debug, PartialEq)]
pub struct SyncTuning {
    /// Skin D bound in diameters. Larger skins mean wider columns (more candidates per
    /// prediction) but longer substeps; 1.0 (columns of ~3 diameters) is where the elastic
    /// benchmark is fastest at n = 0.02.
    pub max_skin: f64,
    /// The speed, in units of the rms speed, that may cross the skin in one substep without an
    /// escape event. 2 leaves ~0.7% of a Maxwellian gas faster: binned at their midpoints in a
    /// call's first substep (up to twice that speed), escaping in the later ones.
    pub skin_speeds: f64,
    /// Smallest column side (diameters). Columns narrower than the skin needs cost more in
    /// bookkeeping than they save in pair tests; see `granular bench engine`.
    pub min_cell_width: f64,
    /// Which regime advances a call: [`Regime::Auto`] (the default) lets the engine choose
    /// from the step, the speeds and the density; the others force one (tests, benchmarks).
    pub regime: Regime,
}

impl SyncTuning {
    /// The default tuning with `regime` forced.
    pub fn with_regime(regime: Regime) -> Self {
        Self {
            regime,
            ..Self::default()
        }
    }
}

impl Default for SyncTuning {
    fn default() -> Self {
        Self {
            max_skin: 1.0,
            skin_speeds: 2.0,
            min_cell_width: 2.0,
            regime: Regime::Auto,
        }
    }
}
