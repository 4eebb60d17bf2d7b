//! Run-time safety checks: a run stops with a clear message, and with the last good state, on
//! non-finite numbers, on mechanical energy growing without a source, or on overlaps beyond a
//! set fraction of the radius.

use super::particles::Sphere;
use super::world::World;
use crate::laws::ContactLaw;
use crate::scene::schema::WatchdogSpec;

/// Why a run was stopped.
#[derive(Debug, Clone)]
pub struct WatchdogError {
    pub time: f64,
    pub step: u64,
    pub message: String,
    /// State at the last check that passed (time, spheres).
    pub last_good: Option<(f64, Vec<Sphere>)>,
}

impl std::fmt::Display for WatchdogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "watchdog stopped the run at t = {:.6} s (step {}): {}",
            self.time, self.step, self.message
        )
    }
}

impl std::error::Error for WatchdogError {}

pub struct Watchdog {
    spec: WatchdogSpec,
    /// Mechanical energy at the start plus what sources have added since (J).
    budget: f64,
    /// Energy scale for the tolerance (J).
    scale: f64,
    last_good: Option<(f64, Vec<Sphere>)>,
    next_check: u64,
}

impl Watchdog {
    /// Starts watching `world` as it is now.
    pub fn new<M: ContactLaw>(spec: &WatchdogSpec, world: &World<M>) -> Self {
        let e = world.energies();
        // Tolerance scale: the start energy, or the energy to lift every particle by one
        // radius, whichever is larger, so a resting packing is not held to round-off.
        let g = world.gravity.length();
        let p = &world.particles;
        let lift: f64 = (0..p.len()).map(|i| p.mass[i] * g * p.radius[i]).sum();
        let potential_floor = world.potential_floor();
        let start = e.total() - potential_floor;
        Watchdog {
            spec: spec.clone(),
            budget: e.total() + world.removed_energy,
            scale: start.abs().max(lift).max(f64::MIN_POSITIVE),
            last_good: Some((world.time, world.spheres())),
            next_check: world.steps + spec.check_every,
        }
    }

    /// Checks the world if a check is due. Cheap when not due.
    #[inline]
    pub fn check<M: ContactLaw>(&mut self, world: &World<M>) -> Result<(), WatchdogError> {
        if world.steps < self.next_check {
            return Ok(());
        }
        self.next_check = world.steps + self.spec.check_every;
        self.check_now(world)
    }

    /// Steps from `world`'s to the next due check (at least one): a stretch of
    /// [`World::advance`] that long, checked at its end, is checked as often as single steps.
    pub fn steps_until_due<M: ContactLaw>(&self, world: &World<M>) -> u64 {
        self.next_check.saturating_sub(world.steps).max(1)
    }

    pub fn check_now<M: ContactLaw>(&mut self, world: &World<M>) -> Result<(), WatchdogError> {
        let fail = |this: &Self, message: String| WatchdogError {
            time: world.time,
            step: world.steps,
            message,
            last_good: this.last_good.clone(),
        };
        let p = &world.particles;
        for i in 0..p.len() {
            if !(p.pos[i].is_finite() && p.vel[i].is_finite() && p.omega[i].is_finite()) {
                return Err(fail(
                    self,
                    format!(
                        "particle {} has a non-finite position or velocity (the time step is probably too large for the contact stiffness)",
                        p.id[i]
                    ),
                ));
            }
        }
        let (frac, a, b) = world.max_overlap();
        if frac > self.spec.max_overlap_fraction {
            let with = match b {
                Some(b) => format!("particles {a} and {b}"),
                None => format!("particle {a} and a wall"),
            };
            return Err(fail(
                self,
                format!(
                    "overlap of {:.1}% of the radius between {with}, above watchdog.max_overlap_fraction = {} (impact too fast for this stiffness, or dt too large)",
                    100.0 * frac,
                    self.spec.max_overlap_fraction
                ),
            ));
        }
        let e = world.energies().total() + world.removed_energy;
        if e > self.budget + self.spec.energy_tolerance * self.scale {
            return Err(fail(
                self,
                format!(
                    "mechanical energy grew from {:.6e} J to {:.6e} J without a source (more than watchdog.energy_tolerance = {} of {:.3e} J): numerical instability",
                    self.budget, e, self.spec.energy_tolerance, self.scale
                ),
            ));
        }
        self.last_good = Some((world.time, world.spheres()));
        Ok(())
    }
}
