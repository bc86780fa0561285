//! Special functions for the multipath statistics (Sec. II-A) and the Rician pdf (Sec. III-A).
//!
//! | function | definition | used for |
//! |---|---|---|
//! | [`digamma`] | psi(x) = d/dx ln Gamma(x) | E{ln Upsilon_mp} (Nakagami, Rician series) |
//! | [`trigamma`] | psi'(x) | Var{ln Upsilon_mp} |
//! | [`ln_gamma`] | ln Gamma(x) | Nakagami pdf |
//! | [`exp_int_e1`] | E1(x) = int_x^inf e^{-t} / t dt | Rician E{ln Upsilon_mp} |
//! | [`ein`] | Ein(x) = int_0^x (1 - e^{-t}) / t dt = E1(x) + gamma + ln x | same, small K |
//! | [`bessel_i0e`] | e^{-x} I0(x) | Rician pdf without overflow |
//! | [`exp`] | e^x | every correlation e^{-d/beta} (Eq. 2), vectorised |
//!
//! All are for real arguments in the stated domain (NaN outside it), accurate to a few ulp
//! relative (about 1e-15), and checked against reference values from scipy/mpmath in the tests.

/// e^x to ~1 ulp (relative error < 4e-16), as straight-line IEEE arithmetic that the
/// compiler vectorises (a libm call does not): `x = k ln 2 + r` with |r| <= ln 2 / 2, a
/// degree-13 Taylor polynomial for e^r (truncation < 5e-18), and 2^k from the exponent bits.
/// Results below the normal range flush to 0 (x < -708.39); x > 709.78 gives inf; NaN stays
/// NaN. The same function on every CPU and in every kernel, so results do not depend on the
/// platform's libm.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const MIN: f64 = -708.39;
    const MAX: f64 = 709.78;
    // 1.5 * 2^52: adding it rounds to an integer (round half to even).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // 1 / n! for n = 13 down to 2.
    const INV_FACT: [f64; 12] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
    ];
    let u = x.clamp(MIN, MAX);
    let shifted = u * std::f64::consts::LOG2_E + SHIFT;
    let k = shifted - SHIFT;
    let r = (u - k * LN2_HI) - k * LN2_LO;
    let mut p = INV_FACT[0];
    for c in &INV_FACT[1..] {
        p = p * r + c;
    }
    let er = (p * r + 1.0) * r + 1.0;
    // k in [-1022, 1024] is the low mantissa bits of `shifted` (integer ops only: a float to
    // int conversion would not vectorise without AVX-512DQ). 2^k as two factors so that
    // k = 1024 does not overflow the exponent field.
    let ki = shifted.to_bits().wrapping_sub(SHIFT.to_bits()) as i64;
    let k1 = ki >> 1;
    let s1 = f64::from_bits(((k1 + 1023) as u64) << 52);
    let s2 = f64::from_bits(((ki - k1 + 1023) as u64) << 52);
    let y = er * s1 * s2;
    if x < MIN {
        0.0
    } else if x > MAX {
        f64::INFINITY
    } else {
        y
    }
}

/// The Euler-Mascheroni constant gamma.
pub const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// Below this argument the recurrences shift x upwards before the asymptotic series is used.
const ASYMPTOTIC_FROM: f64 = 10.0;

/// Digamma psi(x) for x > 0: recurrence psi(x) = psi(x + 1) - 1/x up to x >= 10, then the
/// asymptotic series ln x - 1/(2x) - sum B_2k / (2k x^2k) (truncated after x^-14, error < 1e-16).
pub fn digamma(x: f64) -> f64 {
    if !(x > 0.0) {
        return f64::NAN;
    }
    let mut x = x;
    let mut acc = 0.0;
    while x < ASYMPTOTIC_FROM {
        acc -= 1.0 / x;
        x += 1.0;
    }
    let r = 1.0 / (x * x);
    // B_2k / (2k) for k = 1..7.
    let series = r
        * (1.0 / 12.0
            - r * (1.0 / 120.0
                - r * (1.0 / 252.0 - r * (1.0 / 240.0 - r * (1.0 / 132.0 - r * (691.0 / 32760.0 - r / 12.0))))));
    acc + x.ln() - 0.5 / x - series
}

/// Trigamma psi'(x) for x > 0: recurrence psi'(x) = psi'(x + 1) + 1/x^2 up to x >= 10, then
/// 1/x + 1/(2x^2) + sum B_2k / x^(2k+1) (truncated after x^-15, error < 1e-16).
pub fn trigamma(x: f64) -> f64 {
    if !(x > 0.0) {
        return f64::NAN;
    }
    let mut x = x;
    let mut acc = 0.0;
    while x < ASYMPTOTIC_FROM {
        acc += 1.0 / (x * x);
        x += 1.0;
    }
    let r = 1.0 / (x * x);
    // B_2k for k = 1..7.
    let series = r
        * (1.0 / 6.0
            - r * (1.0 / 30.0
                - r * (1.0 / 42.0 - r * (1.0 / 30.0 - r * (5.0 / 66.0 - r * (691.0 / 2730.0 - r * 7.0 / 6.0))))));
    acc + (1.0 + 0.5 / x + series) / x
}

/// ln Gamma(x) for x > 0: shift to x >= 10, then Stirling's series with terms up to x^-13
/// (absolute error below 5e-15 for x < 10 from the shift, relative 1e-15 above).
pub fn ln_gamma(x: f64) -> f64 {
    if !(x > 0.0) {
        return f64::NAN;
    }
    let mut x = x;
    let mut prod = 1.0;
    while x < ASYMPTOTIC_FROM {
        prod *= x;
        x += 1.0;
    }
    let r = 1.0 / (x * x);
    // B_2k / (2k (2k - 1)) for k = 1..7.
    let series = (1.0 / 12.0
        - r * (1.0 / 360.0
            - r * (1.0 / 1260.0 - r * (1.0 / 1680.0 - r * (1.0 / 1188.0 - r * (691.0 / 360_360.0 - r / 156.0))))))
        / x;
    (x - 0.5) * x.ln() - x + 0.5 * (2.0 * std::f64::consts::PI).ln() + series - prod.ln()
}

/// Ein(x) = sum_{k>=1} (-1)^{k+1} x^k / (k k!) = E1(x) + gamma + ln x for x >= 0 (Ein(0) = 0).
/// The series is used for x <= 1, the identity with [`exp_int_e1`] above.
pub fn ein(x: f64) -> f64 {
    if !(x >= 0.0) {
        return f64::NAN;
    }
    if x > 1.0 {
        return exp_int_e1(x) + EULER_GAMMA + x.ln();
    }
    let mut term = 1.0; // (-1)^{k+1} x^k / k!
    let mut sum = 0.0;
    for k in 1..60 {
        let kf = f64::from(k);
        term *= if k == 1 { x } else { -x / kf };
        let add = term / kf;
        sum += add;
        if add.abs() <= 1e-17 * sum.abs() {
            break;
        }
    }
    sum
}

/// Exponential integral E1(x) = int_x^inf e^{-t} / t dt for x > 0: -gamma - ln x + Ein(x) for
/// x <= 1, the continued fraction (modified Lentz) e^{-x} / (x + 1 - 1/(x + 3 - 4/(x + 5 - ...)))
/// above.
pub fn exp_int_e1(x: f64) -> f64 {
    if !(x > 0.0) {
        return if x == 0.0 { f64::INFINITY } else { f64::NAN };
    }
    if x <= 1.0 {
        return -EULER_GAMMA - x.ln() + ein(x);
    }
    let tiny = 1e-300;
    let mut b = x + 1.0;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..1000 {
        let an = -f64::from(i * i);
        b += 2.0;
        d = 1.0 / (an * d + b);
        c = b + an / c;
        let del = c * d;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h * (-x).exp()
}

/// Exponentially scaled modified Bessel function of order zero, e^{-|x|} I0(x): the power series
/// sum (x^2/4)^k / (k!)^2 (all terms positive, no cancellation) for |x| <= 30, the asymptotic
/// series (2 pi x)^{-1/2} sum prod_{j<=k} (2j - 1)^2 / (8 j x) above (truncation error < e^{-2x}).
pub fn bessel_i0e(x: f64) -> f64 {
    let x = x.abs();
    if x.is_nan() {
        return f64::NAN;
    }
    if x <= 30.0 {
        let q = 0.25 * x * x;
        let mut term = 1.0;
        let mut sum = 1.0;
        for k in 1..200 {
            let kf = f64::from(k);
            term *= q / (kf * kf);
            sum += term;
            if term <= 1e-17 * sum {
                break;
            }
        }
        return sum * (-x).exp();
    }
    let mut term = 1.0;
    let mut sum = 1.0;
    for k in 1..100 {
        let kf = f64::from(k);
        let next = term * (2.0 * kf - 1.0).powi(2) / (8.0 * kf * x);
        if next >= term {
            break;
        }
        term = next;
        sum += term;
        if term <= 1e-17 * sum {
            break;
        }
    }
    sum / (2.0 * std::f64::consts::PI * x).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn exp_matches_libm_to_two_ulp_over_the_normal_range() {
        let mut worst: f64 = 0.0;
        for i in 0..200_001 {
            let x = -708.0 + 1417.0 * f64::from(i) / 200_000.0;
            let (got, want) = (exp(x), x.exp());
            worst = worst.max((got - want).abs() / want);
        }
        for i in 0..100_001 {
            let x = -1.0 + 2.0 * f64::from(i) / 100_000.0; // correlations live here
            worst = worst.max((exp(x) - x.exp()).abs() / x.exp());
        }
        assert!(worst < 4.5e-16, "worst relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
    }

    // Reference values: mpmath 1.3 at 30 digits (scipy.special agrees to ~1e-15).
    #[test]
    fn digamma_matches_reference() {
        assert_relative_eq!(digamma(1.0), -EULER_GAMMA, max_relative = 1e-15);
        assert_relative_eq!(digamma(0.5), -1.963_510_026_021_423_5, max_relative = 1e-15);
        assert_relative_eq!(digamma(3.3), 1.034_822_489_059_621_7, max_relative = 1e-14);
        assert_relative_eq!(digamma(1e-3), -1_000.575_571_931_810_3, max_relative = 1e-14);
        assert_relative_eq!(digamma(1234.5), 7.118_016_231_827_998, max_relative = 1e-15);
        assert!(digamma(0.0).is_nan() && digamma(-1.0).is_nan());
    }

    #[test]
    fn trigamma_matches_reference() {
        let pi2_6 = std::f64::consts::PI.powi(2) / 6.0;
        assert_relative_eq!(trigamma(1.0), pi2_6, max_relative = 1e-15);
        assert_relative_eq!(trigamma(0.5), 3.0 * pi2_6, max_relative = 1e-15);
        assert_relative_eq!(trigamma(3.3), 0.353_501_541_841_061_8, max_relative = 1e-14);
        assert_relative_eq!(trigamma(1234.5), 8.103_727_271_269_667e-4, max_relative = 1e-14);
    }

    #[test]
    fn ln_gamma_matches_reference() {
        assert_relative_eq!(ln_gamma(1.0), 0.0, epsilon = 5e-15);
        assert_relative_eq!(ln_gamma(2.0), 0.0, epsilon = 5e-15);
        assert_relative_eq!(ln_gamma(0.5), 0.5 * std::f64::consts::PI.ln(), epsilon = 5e-15);
        assert_relative_eq!(ln_gamma(3.3), 0.987_098_577_894_734_4, epsilon = 5e-15);
        assert_relative_eq!(ln_gamma(150.25), 601.261_504_032_499_7, max_relative = 1e-15);
    }

    #[test]
    fn e1_and_ein_match_reference() {
        assert_relative_eq!(exp_int_e1(0.1), 1.822_923_958_419_390_6, max_relative = 1e-15);
        assert_relative_eq!(exp_int_e1(1.0), 0.219_383_934_395_520_27, max_relative = 2e-15);
        assert_relative_eq!(exp_int_e1(1.0 + 1e-9), 0.219_383_934_027_640_83, max_relative = 1e-14);
        assert_relative_eq!(exp_int_e1(5.0), 1.148_295_591_275_325_8e-3, max_relative = 1e-14);
        assert_relative_eq!(exp_int_e1(50.0), 3.783_264_029_550_459e-24, max_relative = 1e-14);
        assert_eq!(exp_int_e1(800.0), 0.0);
        assert_relative_eq!(ein(1e-8), 1e-8 - 0.25e-16, max_relative = 1e-15);
        assert_relative_eq!(ein(1.0), 0.796_599_599_297_053_1, max_relative = 1e-15);
        assert_eq!(ein(0.0), 0.0);
    }

    #[test]
    fn bessel_i0e_matches_reference() {
        assert_relative_eq!(bessel_i0e(0.0), 1.0, max_relative = 1e-16);
        assert_relative_eq!(bessel_i0e(1.0), 0.465_759_607_593_640_4, max_relative = 1e-15);
        assert_relative_eq!(bessel_i0e(-1.0), 0.465_759_607_593_640_4, max_relative = 1e-15);
        assert_relative_eq!(bessel_i0e(10.0), 0.127_833_337_163_428_6, max_relative = 1e-14);
        assert_relative_eq!(bessel_i0e(29.9), 7.326_921_904_600_191e-2, max_relative = 1e-14);
        assert_relative_eq!(bessel_i0e(30.1), 7.302_329_413_106_094e-2, max_relative = 1e-14);
        assert_relative_eq!(bessel_i0e(1000.0), 1.261_724_045_589_125_7e-2, max_relative = 1e-14);
    }
}
