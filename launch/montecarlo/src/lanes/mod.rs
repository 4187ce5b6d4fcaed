//! Monte Carlo runs in SIMD lanes: `L` runs of one condition step together, one per lane of
//! `f64` vectors (eight on AVX-512, four on AVX2, two elsewhere), and each gives the scalar
//! loop's result bit for bit.
//!
//! Why: a campaign runs the closed loop some 10⁸ times, and one step is a few hundred
//! floating-point operations on data that fits in registers. The scalar loop spends its time
//! in the latency of long dependent chains (divisions, square roots, the angle polynomials);
//! independent runs side by side fill the vector units instead, and eight lanes in one
//! AVX-512 register do more of it than four in an AVX2 one.
//!
//! How bit-identity holds: [`simd`]'s lane operations are the scalar IEEE operations lane by
//! lane, [`math`] repeats the unicycle crate's angle functions operation for operation, and
//! [`closed_loop`] repeats the closed loop's arithmetic in the scalar code's order. Where a
//! run leaves the common path (a rejected range, a degenerate fix, the planner's
//! golden-section search, a library call) that lane runs the scalar code from its own state.
//! Every run reads the same normals as the scalar loop (its stream's tape), so the results do
//! not depend on which lane, batch, thread or shard runs it. Tests run both loops on random
//! conditions and compare the bits.
//!
//! [`Width`] is chosen at run time: [`Width::detect`] takes eight lanes where the CPU has
//! AVX-512F, four where it has AVX2 (each loop is then compiled for its instructions, behind
//! `is_x86_feature_detected!`), two elsewhere. `uwbnav montecarlo --lanes` overrides it;
//! `--lanes 1` is the scalar loop. Without AVX-512, `--lanes 8` runs each batch of eight as
//! two of four: there is no portable eight-lane copy of the loop to compile.

// lane loops index every array they touch by the lane: `for i in 0..L` says so
#[allow(clippy::needless_range_loop)]
mod closed_loop;
mod math;
#[allow(clippy::needless_range_loop)]
mod simd;

pub use closed_loop::LaneLoop;

use crate::run::RunResult;

/// How many runs step together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Width {
    /// One run at a time: the scalar loop ([`crate::engine::simulate_with`]).
    Scalar,
    /// Two lanes (SSE2 on x86-64, NEON on aarch64).
    X2,
    /// Four lanes (AVX2 where the CPU has it).
    X4,
    /// Eight lanes (AVX-512 where the CPU has it, else two four-lane batches).
    X8,
}

impl Width {
    /// The widest this CPU runs natively: eight lanes with AVX-512, four with AVX2, two
    /// otherwise.
    pub fn detect() -> Self {
        if avx512() {
            Self::X8
        } else if avx2() {
            Self::X4
        } else {
            Self::X2
        }
    }

    /// Runs per batch.
    pub fn lanes(self) -> usize {
        match self {
            Self::Scalar => 1,
            Self::X2 => 2,
            Self::X4 => 4,
            Self::X8 => 8,
        }
    }

    /// What ran, for meta.json and the log: `f64x8 (AVX-512)`, `f64x4 (AVX2)`, `f64x2`,
    /// `scalar`.
    pub fn describe(self) -> String {
        match self {
            Self::Scalar => "scalar".into(),
            Self::X2 => "f64x2".into(),
            Self::X4 if avx2() => "f64x4 (AVX2)".into(),
            Self::X4 => "f64x4 (as 2 x f64x2: no AVX2)".into(),
            Self::X8 if avx512() => "f64x8 (AVX-512)".into(),
            Self::X8 if avx2() => "f64x8 (as 2 x f64x4 (AVX2): no AVX-512)".into(),
            Self::X8 => "f64x8 (as 4 x f64x2: no AVX-512)".into(),
        }
    }

    /// `auto`, `1` (scalar), `2`, `4` or `8`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.trim() {
            "auto" => Ok(Self::detect()),
            "1" | "scalar" => Ok(Self::Scalar),
            "2" => Ok(Self::X2),
            "4" => Ok(Self::X4),
            "8" => Ok(Self::X8),
            _ => Err(format!(
                "`{s}`: expected auto, 1 (the scalar loop), 2, 4 or 8"
            )),
        }
    }
}

fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The anchor counts the lane loop is compiled for.
pub const ANCHOR_COUNTS: std::ops::RangeInclusive<usize> = 3..=6;

/// `closed_loop::run::<L, N>` for the anchor count `ll` has.
#[inline(always)]
fn run_lanes<V: simd::Lanes, const L: usize>(ll: &LaneLoop, tapes: &[&[f64]], out: &mut [RunResult])
where
    f64: simd::ScalarOps<V>,
{
    match ll.anchor_count() {
        3 => closed_loop::run::<V, L, 3>(ll, tapes, out),
        4 => closed_loop::run::<V, L, 4>(ll, tapes, out),
        5 => closed_loop::run::<V, L, 5>(ll, tapes, out),
        6 => closed_loop::run::<V, L, 6>(ll, tapes, out),
        m => unreachable!("LaneLoop::new takes 3 to 6 anchors, not {m}"),
    }
}

/// The four-lane loop compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run4_avx2(ll: &LaneLoop, tapes: &[&[f64]], out: &mut [RunResult]) {
    run_lanes::<simd::Avx4, 4>(ll, tapes, out)
}

/// The eight-lane loop compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run8_avx512(ll: &LaneLoop, tapes: &[&[f64]], out: &mut [RunResult]) {
    run_lanes::<simd::Avx8, 8>(ll, tapes, out)
}

/// Run `ll` once per tape (`tapes[i]`: the normals of run `i`, at least
/// [`LaneLoop::normals`] of them) in batches of `width`, appending the results to `out` in
/// tape order. [`Width::Scalar`] is taken as two lanes: the scalar loop is the engine's.
pub fn simulate(ll: &LaneLoop, width: Width, tapes: &[&[f64]], out: &mut Vec<RunResult>) {
    let need = ll.normals();
    assert!(
        tapes.iter().all(|t| t.len() >= need),
        "a tape shorter than the {need} normals a run may read"
    );
    let l = width.lanes().max(2);
    let mut res = [RunResult::default(); 8];
    for batch in tapes.chunks(l) {
        let res = &mut res[..batch.len()];
        match width {
            #[cfg(target_arch = "x86_64")]
            Width::X8 if avx512() => {
                // SAFETY: the CPU has AVX-512F, the one precondition of calling a function
                // compiled with `target_feature(enable = "avx512f")`.
                #[allow(unsafe_code)]
                unsafe {
                    run8_avx512(ll, batch, res)
                }
            }
            // no AVX-512: the eight runs as two four-lane batches (every lane gives the
            // scalar loop's bits, so the grouping changes nothing but the speed), which spares
            // the build a portable eight-lane copy of the loop
            Width::X8 => {
                for (b, r) in batch.chunks(4).zip(res.chunks_mut(4)) {
                    run4(ll, b, r)
                }
            }
            Width::X4 => run4(ll, batch, res),
            Width::X2 | Width::Scalar => run_lanes::<simd::F<2>, 2>(ll, batch, res),
        }
        out.extend_from_slice(res);
    }
}

/// One batch of at most four runs: on AVX2 where the CPU has it, else as two pairs.
fn run4(ll: &LaneLoop, batch: &[&[f64]], res: &mut [RunResult]) {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU has AVX2, the one precondition of calling a function compiled
        // with `target_feature(enable = "avx2")`.
        #[allow(unsafe_code)]
        unsafe {
            return run4_avx2(ll, batch, res);
        }
    }
    run_lanes::<simd::F<4>, 4>(ll, batch, res)
}

#[cfg(test)]
mod tests;
