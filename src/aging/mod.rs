//! Ageing kinetics of fresh mortar: what changes with elapsed time after mixing.
//!
//! Two mechanisms (see `docs/model.md` for every equation and its source):
//!
//! * physical flocculation (reversible, thixotropy) -> [`flocculation`]: the fraction of
//!   flocculated particles `N_f/N_d0` grows with *rest time*, sets the parallel-bond force
//!   `F_b = f_e * F_ave * N_f/N_d0`, and is reset by re-mixing;
//! * hydration (irreversible) -> [`hydration`]: the degree of hydration `alpha(t_e)` grows
//!   with the *equivalent age* `t_e` ([`mod@equivalent_age`], temperature-corrected with an
//!   activation energy from [`activation`]) and sets the number of hydrated particles
//!   `N_h = N * c_h * alpha` that the DEM groups into clumps.
//!
//! [`history`] combines both along a time line of rests and re-mixes.
//!
//! Units: SI throughout (s, K, J/mol, Pa, Pa s, m, kg, N). Times are seconds after the end of
//! the initial mixing.

pub mod activation;
pub mod apply;
pub mod equivalent_age;
pub mod flocculation;
pub mod frozen;
pub mod history;
pub mod hydration;

pub use activation::{activation_energy, Binder};
pub use equivalent_age::{equivalent_age, EquivalentAgeClock, TemperatureHistory};
pub use flocculation::{
    bond_force, n0_from_binder, remix_all, tau_f_from_mix, AnyFlocculationLaw, BondAgingState,
    FlocculationLaw, LinearBuildUp, Perikinetic,
};
pub use history::{default_mortar, state_at, AgingModel, AgingState, Event, History};
pub use hydration::{
    hydrated_count, AnyHydrationLaw, ExponentialThreeParam, HydrationLaw, NucleationGrowth,
};

/// Universal gas constant R used by the equivalent-age function, J/(mol K)
/// (value prescribed for the Freiesleben Hansen & Pedersen 1977 function).
pub const GAS_CONSTANT: f64 = 8.314;

/// Boltzmann constant k_B, J/K (exact SI value since 2019).
pub const BOLTZMANN: f64 = 1.380_649e-23;

/// Default reference temperature of the equivalent age, K (20 °C).
pub const T_REF_DEFAULT: f64 = 293.15;

/// Errors of the ageing module. Every message names the offending field or entry and what
/// was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgingError {
    /// A scalar parameter is out of its domain.
    #[error("{context}: `{field}` = {value} is invalid, expected {expected}")]
    InvalidParameter {
        /// Which function or struct was given the value.
        context: &'static str,
        /// Name of the field or argument.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What was expected, in words.
        expected: &'static str,
    },
    /// An entry of a temperature table is wrong.
    #[error("temperature table entry {index}: {message}")]
    InvalidTable {
        /// Zero-based index of the entry.
        index: usize,
        /// What is wrong with it.
        message: String,
    },
    /// An event of a history is wrong.
    #[error("history event {index}: {message}")]
    InvalidEvent {
        /// Zero-based index of the event in `History::events`.
        index: usize,
        /// What is wrong with it.
        message: String,
    },
}

/// Checks that `value` is finite and `> 0`.
pub(crate) fn check_positive(
    context: &'static str,
    field: &'static str,
    value: f64,
) -> Result<(), AgingError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(AgingError::InvalidParameter {
            context,
            field,
            value,
            expected: "a finite number > 0",
        })
    }
}

/// Checks that `value` is finite and `>= 0`.
pub(crate) fn check_non_negative(
    context: &'static str,
    field: &'static str,
    value: f64,
) -> Result<(), AgingError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(AgingError::InvalidParameter {
            context,
            field,
            value,
            expected: "a finite number >= 0",
        })
    }
}

/// Checks that `value` is a fraction in [0, 1].
pub(crate) fn check_fraction(
    context: &'static str,
    field: &'static str,
    value: f64,
) -> Result<(), AgingError> {
    if value.is_finite() && (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(AgingError::InvalidParameter {
            context,
            field,
            value,
            expected: "a mass fraction in [0, 1] (not a percentage)",
        })
    }
}
