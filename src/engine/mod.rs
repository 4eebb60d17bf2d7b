//! The native DEM engine: particle state, neighbour search, walls, the step pipeline and the
//! watchdog. Contact laws live in [`crate::laws`]; the engine is generic over them.

#[cfg(target_arch = "x86_64")]
pub mod avx2_kick; // performance issue: the kicks and drift with AVX2
#[cfg(target_arch = "x86_64")]
pub mod avx2_pairs; // performance issue: the pair kernel where AVX-512 is missing
#[cfg(target_arch = "x86_64")]
pub mod avx2_scan; // performance issue: the list rebuild's distance test with AVX2
#[cfg(target_arch = "x86_64")]
pub mod avx2_walls; // performance issue: the wall contact law with AVX2
#[cfg(target_arch = "x86_64")]
mod avx2_wide; // performance issue: the AVX2 law on one vector or two in lockstep
#[cfg(target_arch = "x86_64")]
pub mod avx512_kick; // performance issue: the vector kicks and drift
#[cfg(target_arch = "x86_64")]
pub mod avx512_pairs; // performance issue: the vector pair kernel
#[cfg(target_arch = "x86_64")]
pub mod avx512_scan; // performance issue: the vector distance test of the list rebuild
#[cfg(target_arch = "x86_64")]
pub mod avx512_walls; // performance issue: the vector wall contact law
pub mod bonds; // bonds issue
pub mod clumps; // bonds issue
pub mod face_slots; // performance issue: wall contacts read from a plane, history kept per sphere
pub mod force_pass;
pub mod kernel; // performance issue
mod kick_check; // tests of the vector kicks
pub mod neighbour;
mod pair_prefetch; // performance issue: the vector kernels' partners fetched ahead
mod pair_sums; // performance issue: the vector kernels' force sums
mod partial_rebuild; // performance issue: only the movers' pairs scanned again
pub mod particles;
pub mod split_fill; // performance issue: rebuild arrays written by the thread that reads them
pub mod team;
mod wall_check; // tests of the vector wall laws
pub mod walls;
pub mod watchdog;
pub mod world;

pub use kernel::{KernelChoice, PairKernel};
#[cfg(target_arch = "x86_64")]
pub use pair_prefetch::FROM_SPHERES as PREFETCH_FROM_SPHERES;
pub use particles::{Particles, Sphere};
pub use watchdog::{Watchdog, WatchdogError};
pub use world::{Exit, StepView, World};
