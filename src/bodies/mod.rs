//! Rigid bodies made of spheres (clumps): mass properties of a set of member spheres
//! ([`mass_properties()`]), the rotation integrator of an aspherical body ([`rotation`]), and
//! the clump shape and state ([`clump`]). The engine glue (members as particles, forces summed
//! into the body, neighbour-list exclusion) is in `crate::engine::clumps`.

pub mod clump;
pub mod mass_properties;
pub mod rotation;

pub use clump::{ClumpShape, RigidBody};
pub use mass_properties::{mass_properties, MassError, MassMethod, MassProperties, MemberSphere};
