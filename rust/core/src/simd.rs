//! Run-time CPU dispatch for the hot loops (ARCHITECTURE.md sec. 4), with identical results
//! on every CPU.
//!
//! The crate is built for the baseline x86-64 target (SSE2), so that a wheel runs anywhere.
//! [`multiversion!`] compiles one plain-Rust kernel three times: for AVX-512F, for AVX2, and
//! for the baseline. At run time it picks the widest variant the CPU has (std caches the
//! feature test, so a call costs one atomic load).
//!
//! Every kernel fixes its arithmetic order in the source. Lanes are independent, fixed-width
//! accumulator arrays are reduced in a written-out order, and there is no FMA contraction
//! (Rust never contracts `a * b + c`). A wider vector therefore runs the same IEEE operations
//! on more lanes at once, and all three variants return bit-identical results. The same seed
//! gives the same numbers on any x86-64 CPU, whatever its vector width. The tests check this
//! by calling the baseline variant directly ([`force_baseline`]).

use std::sync::atomic::{AtomicBool, Ordering};

/// Set by tests to run the baseline variant even on an AVX-512 CPU.
static BASELINE_ONLY: AtomicBool = AtomicBool::new(false);

/// Makes every [`multiversion!`] kernel run its baseline (SSE2) variant (`true`) or the
/// widest one the CPU supports (`false`, the default). For tests of ISA independence.
pub fn force_baseline(on: bool) {
    BASELINE_ONLY.store(on, Ordering::Relaxed);
}

/// Which variant [`multiversion!`] runs: 2 = AVX-512F, 1 = AVX2, 0 = baseline.
#[inline]
pub fn level() -> u8 {
    if BASELINE_ONLY.load(Ordering::Relaxed) {
        return 0;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return 2;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return 1;
        }
    }
    0
}

/// Defines `fn name(args) -> ret { body }` compiled for AVX-512F, AVX2 and the baseline,
/// and dispatches at run time ([`level`]). The body must be plain safe Rust without generic
/// parameters. Its arithmetic order is its result, on every variant (module docs).
macro_rules! multiversion {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn generic($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            fn avx512($($arg: $ty),*) $(-> $ret)? { generic($($arg),*) }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn avx2($($arg: $ty),*) $(-> $ret)? { generic($($arg),*) }
            #[allow(unsafe_code)] // calling a target_feature fn after detecting the feature
            match $crate::simd::level() {
                // SAFETY: `level` returned 2 only after detecting AVX-512F on this CPU.
                #[cfg(target_arch = "x86_64")]
                2 => unsafe { avx512($($arg),*) },
                // SAFETY: `level` returned 1 only after detecting AVX2 on this CPU.
                #[cfg(target_arch = "x86_64")]
                1 => unsafe { avx2($($arg),*) },
                _ => generic($($arg),*),
            }
        }
    };
}
pub(crate) use multiversion;

/// Lanes of [`dot`]: 16 independent partial sums (two AVX-512 registers, four AVX2 ones).
const DOT_LANES: usize = 16;

/// `sum_i a_i b_i` in a fixed order: lane j sums the entries j, j + 16, ... (the tail too),
/// then the 16 lanes are reduced as a balanced tree. Inlined into the kernels that call it.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    dot_n(a, [b])[0]
}

/// `[a . b_0, ..., a . b_{N-1}]` in one pass over `a`, each in exactly [`dot`]'s order.
#[inline(always)]
pub fn dot_n<const N: usize>(a: &[f64], bs: [&[f64]; N]) -> [f64; N] {
    let n = bs.iter().fold(a.len(), |n, b| n.min(b.len()));
    let a = &a[..n];
    let bs: [&[f64]; N] = std::array::from_fn(|r| &bs[r][..n]);
    let mut acc = [[0.0; DOT_LANES]; N];
    let full = n / DOT_LANES * DOT_LANES;
    for c in (0..full).step_by(DOT_LANES) {
        let x = &a[c..c + DOT_LANES];
        for (acc, b) in acc.iter_mut().zip(&bs) {
            let y = &b[c..c + DOT_LANES];
            for j in 0..DOT_LANES {
                acc[j] += x[j] * y[j];
            }
        }
    }
    // The tail into the first lanes (independent adds, not a serial chain).
    for (acc, b) in acc.iter_mut().zip(&bs) {
        for j in 0..n - full {
            acc[j] += a[full + j] * b[full + j];
        }
    }
    acc.map(|mut acc| {
        let mut w = DOT_LANES / 2;
        while w > 0 {
            for j in 0..w {
                acc[j] += acc[j + w];
            }
            w /= 2;
        }
        acc[0]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    multiversion! {
        fn dot_mv(a: &[f64], b: &[f64]) -> f64 {
            dot(a, b)
        }
    }

    #[test]
    fn dot_is_the_same_on_every_variant_and_close_to_the_exact_sum() {
        let a: Vec<f64> = (0..103).map(|i| (f64::from(i) * 0.37).sin()).collect();
        let b: Vec<f64> = (0..103).map(|i| (f64::from(i) * 0.11).cos() * 1e3).collect();
        let wide = dot_mv(&a, &b);
        force_baseline(true);
        let base = dot_mv(&a, &b);
        force_baseline(false);
        assert_eq!(wide.to_bits(), base.to_bits());
        let exact: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((wide - exact).abs() <= 1e-12 * a.iter().zip(&b).map(|(x, y)| (x * y).abs()).sum::<f64>());
    }
}
