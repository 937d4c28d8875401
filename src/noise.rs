//! The thermostat's noise as plain data: the law of the kick variable xi ([`NoiseLaw`]) and the
//! parameters of one kick ([`KickParams`]), which the kinetic theory, the scenes and the stages
//! (`src/stages/`, which run the kicks on the CPU and the GPU) all speak.

/// Law of the kick variable xi (per particle, per component, per step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum NoiseLaw {
    /// xi uniform in [-1/2, 1/2): `centered_uniform(w[k])` of Philox words 0, 1, 2 for x, y, z.
    /// Variance 1/12. The study's thermostat, hence the default.
    #[default]
    Uniform,
    /// xi standard normal (variance 1), by Box-Muller on the four Philox words computed in f32
    /// on both backends (see `stages::kick::gaussian_xi`): heats 12x faster than `Uniform` at equal
    /// amplitude. An option for testing the discreteness bias, never the default.
    Gaussian,
    /// xi normal with the uniform law's variance 1/12: the same heating rate r / 12 and the
    /// same continuum limit as the study's `Uniform`, with no fourth cumulant, so no
    /// first-order dt bias of a2 (README "Accuracy against cost"). Run as the `Gaussian`
    /// kernel at amplitude A / sqrt(12), rounded once in f64 on the host
    /// ([`KickParams::kernel_form`]), so both backends draw the same increments.
    Matched,
}

impl NoiseLaw {
    /// Variance of one component of xi: the heating per kick is r dt times this.
    pub fn variance(self) -> f64 {
        match self {
            NoiseLaw::Uniform | NoiseLaw::Matched => 1.0 / 12.0,
            NoiseLaw::Gaussian => 1.0,
        }
    }

    /// The scene's spelling (`thermostat.noise`).
    pub fn name(self) -> &'static str {
        match self {
            NoiseLaw::Uniform => "uniform",
            NoiseLaw::Gaussian => "gaussian",
            NoiseLaw::Matched => "matched",
        }
    }
}

/// 1 / sqrt(12), the standard deviation of the uniform law on [-1/2, 1/2), rounded to f64.
pub const UNIFORM_SD: f64 = 0.288_675_134_594_812_9;

/// Parameters of one kick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KickParams {
    /// Run seed (the Philox key).
    pub seed: u64,
    /// Kick counter s (0, 1, 2, ...): the Philox counter's step word.
    pub step: u64,
    /// Amplitude A = sqrt(r dt) (velocity units) with r the heating strength (study: 0.001) and
    /// dt the kick interval: v += A xi per component.
    pub amplitude: f64,
    /// Law of xi.
    pub noise: NoiseLaw,
}

impl KickParams {
    /// The parameters the kernels run: `Matched` becomes `Gaussian` at amplitude
    /// A [`UNIFORM_SD`]; the other laws are unchanged. Every kick kernel (CPU and GPU) starts
    /// from this, so the laws' increments are the same bits on both.
    pub fn kernel_form(&self) -> KickParams {
        match self.noise {
            NoiseLaw::Matched => KickParams {
                noise: NoiseLaw::Gaussian,
                amplitude: self.amplitude * UNIFORM_SD,
                ..*self
            },
            _ => *self,
        }
    }

    /// Amplitude A = sqrt(r dt) for heating strength `r` (velocity^2 per time) and interval `dt`.
    pub fn amplitude_for(r: f64, dt: f64) -> f64 {
        (r * dt).sqrt()
    }
}
