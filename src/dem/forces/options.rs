//! How a world's force kernel runs: per world, so that tests and benchmarks can run the forms
//! side by side (no process-wide switch).

/// The default of `KernelOptions::prefetch_from_particles`: from this many particles on, the dense
/// candidate loop prefetches the partners' velocities, spins, forces and torques (software
/// prefetch changes no value); below it the arrays are in the caches.
pub const PREFETCH_MIN_PARTICLES: usize = 50_000;

/// The form of the batched Hertz kernel's evaluation. Every form gives the same bits for every
/// number (a NaN may come out with another sign bit: the compiler may swap the operands of an
/// addition or multiplication, and x86 returns the first operand's NaN; a NaN state stops the run
/// as non-finite anyway).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Evaluation {
    /// The widest form the processor has: `Avx512`, else `Avx2`, else `Loop`.
    #[default]
    Auto,
    /// The scalar source, compiled for the baseline instruction set.
    Loop,
    /// Four lanes at a time in AVX2 intrinsics.
    Avx2,
    /// The `Avx2` source compiled for AVX-512F/VL (32 vector registers, mask-register selects).
    Avx512,
}

impl Evaluation {
    /// The form that runs on this processor for this setting: `Auto` resolved, and a form whose
    /// instruction set the processor lacks replaced by `Loop`.
    pub fn resolve(self) -> Evaluation {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::is_x86_feature_detected!("avx2");
            let avx512 = avx2 && std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl");
            match self {
                Evaluation::Auto | Evaluation::Avx512 if avx512 => Evaluation::Avx512,
                Evaluation::Auto | Evaluation::Avx2 if avx2 => Evaluation::Avx2,
                _ => Evaluation::Loop,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Evaluation::Loop
    }

    /// Whether this processor can run the form (`Auto` and `Loop` run everywhere).
    pub fn available(self) -> bool {
        matches!(self, Evaluation::Auto) || self.resolve() == self
    }
}

/// Which candidate loop the batched Hertz kernel runs. Both loops fill a batch alike, so the
/// choice changes no result.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CandidateLoop {
    /// Per batch, by the previous batch's share of touching candidates.
    #[default]
    Adaptive,
    /// Only the pair index per candidate; the touching ones are recomputed.
    Lean,
    /// Everything the evaluation needs of every candidate.
    Full,
}

/// How a world's force kernel is run. Every choice gives the same bits; the options exist so that
/// tests and benchmarks can run and compare the forms, per world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct KernelOptions {
    pub evaluation: Evaluation,
    pub candidate_loop: CandidateLoop,
    /// Test candidates four at a time where the processor has AVX2 (else one at a time).
    pub simd_candidates: bool,
    /// From this many particles on, the dense candidate loop prefetches.
    pub prefetch_from_particles: usize,
    /// Run the general kernel (every feature on) instead of the one specialised on the scene.
    pub general: bool,
}

impl Default for KernelOptions {
    fn default() -> KernelOptions {
        KernelOptions {
            evaluation: Evaluation::Auto,
            candidate_loop: CandidateLoop::Adaptive,
            simd_candidates: true,
            prefetch_from_particles: PREFETCH_MIN_PARTICLES,
            general: false,
        }
    }
}
