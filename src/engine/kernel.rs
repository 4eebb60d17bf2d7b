//! Which code evaluates the particle–particle contacts: the scalar reference loop, the
//! AVX-512 kernel ([`super::avx512_pairs`]; with one particle material also the wall contact
//! law, [`super::avx512_walls`]; and the kicks, [`super::avx512_kick`]) or the AVX2 kernel
//! (likewise [`super::avx2_pairs`], [`super::avx2_walls`] and [`super::avx2_kick`]) where the
//! CPU has it and the contact law is one it implements. Chosen at run time; all give identical
//! bits, so the choice is about speed only.

use crate::laws::ContactLaw;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairKernel {
    Scalar,
    Avx2,
    Avx512,
}

impl PairKernel {
    pub fn name(self) -> &'static str {
        match self {
            PairKernel::Scalar => "scalar",
            PairKernel::Avx2 => "avx2",
            PairKernel::Avx512 => "avx512",
        }
    }

    /// Whether this CPU has the instructions of the kernel.
    pub fn cpu_supports(self) -> bool {
        match self {
            PairKernel::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            PairKernel::Avx2 => super::avx2_pairs::cpu_supports(),
            #[cfg(target_arch = "x86_64")]
            PairKernel::Avx512 => super::avx512_pairs::cpu_supports(),
            #[cfg(not(target_arch = "x86_64"))]
            PairKernel::Avx2 | PairKernel::Avx512 => false,
        }
    }

    /// Why the kernel cannot run law `M` here, or `None` if it can.
    pub fn unavailable_for<M: ContactLaw>(self) -> Option<&'static str> {
        match self {
            PairKernel::Scalar => None,
            PairKernel::Avx2 if !self.cpu_supports() => {
                Some("this CPU lacks AVX2 (see the flags in /proc/cpuinfo)")
            }
            PairKernel::Avx512 if !self.cpu_supports() => {
                Some("this CPU lacks AVX-512 F or VL (see the flags in /proc/cpuinfo)")
            }
            _ if M::VECTOR_HERTZ.is_none() => Some(
                "the vector kernels implement hertz_mindlin with tangential = \"total\" and no \
                 rolling_resistance only",
            ),
            _ => None,
        }
    }

    /// The fastest kernel that runs law `M` on this CPU.
    pub fn best_for<M: ContactLaw>() -> Self {
        [PairKernel::Avx512, PairKernel::Avx2]
            .into_iter()
            .find(|k| k.unavailable_for::<M>().is_none())
            .unwrap_or(PairKernel::Scalar)
    }

    /// Slowest first: the scalar reference, then AVX2, then AVX-512.
    pub fn rank(self) -> u8 {
        match self {
            PairKernel::Scalar => 0,
            PairKernel::Avx2 => 1,
            PairKernel::Avx512 => 2,
        }
    }
}

/// A kernel choice as given on a command line: `auto` (the best for the law on this CPU),
/// `scalar`, `avx2` or `avx512`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum KernelChoice {
    #[default]
    Auto,
    Fixed(PairKernel),
}

impl std::str::FromStr for KernelChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(KernelChoice::Auto),
            "scalar" => Ok(KernelChoice::Fixed(PairKernel::Scalar)),
            "avx2" => Ok(KernelChoice::Fixed(PairKernel::Avx2)),
            "avx512" => Ok(KernelChoice::Fixed(PairKernel::Avx512)),
            _ => Err(format!(
                "unknown pair kernel '{s}': expected auto, scalar, avx2 or avx512"
            )),
        }
    }
}
