//! Fast single-precision logistic sigmoid and hyperbolic tangent for the LSTM's gates.
//!
//! The standard library's `f32::exp` and `f32::tanh` are calls into libm, one element at a
//! time; over the 480 gates of each of the 100 steps they took about as long as the matrix
//! products. These versions use only arithmetic, comparisons and bit casts, so the compiler
//! turns a loop over a slice into SIMD code, and they are accurate to a few units in the last
//! place of an f32 (the tests check them against f64).
//!
//! - `exp` is the classic Cephes `expf`: `exp(x) = 2^k exp(r)` with `k = round(x / ln 2)` and
//!   `|r| <= ln(2) / 2`, a degree-6 polynomial for `exp(r)`, and `2^k` written straight into
//!   the exponent bits.
//! - `tanh` is the odd rational minimax approximation of degree 13/6 that Eigen, XLA and
//!   ONNX Runtime's MLAS use, on `[-7.9053, 7.9053]` (outside, tanh rounds to +-1 in f32).
//!   Being odd, it keeps its relative accuracy near zero, where `1 - 2 / (exp(2x) + 1)` would
//!   cancel.

/// `x` limited to `[low, high]`; a NaN passes through.
#[inline(always)]
fn clamp(x: f32, low: f32, high: f32) -> f32 {
    if x < low {
        low
    } else if x > high {
        high
    } else {
        x
    }
}

/// `exp(x)`, with `x` limited to `[-87, 88]` so the result stays a normal f32 (from about
/// `1.6e-38` to `1.7e38`).
#[inline(always)]
fn exp(x: f32) -> f32 {
    // ln 2 split into a part with few mantissa bits (so n * LN2_HI is exact) and the rest.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Adding 1.5 * 2^23 rounds to an integer (f32's spacing there is 1) and leaves that
    // integer in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    let x = clamp(x, -87.0, 88.0);
    let shifted = x * std::f32::consts::LOG2_E + ROUND;
    let n = shifted - ROUND;
    let k = shifted.to_bits().wrapping_sub(ROUND.to_bits()) as i32;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.987_569_1e-4;
    let p = p * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_6e-1;
    let p = p * r + 0.5;
    let exp_r = p * (r * r) + r + 1.0;
    // 2^k for k in [-126, 127]: the biased exponent k + 127 and a zero mantissa.
    exp_r * f32::from_bits(((k + 127) as u32) << 23)
}

/// The logistic function `1 / (1 + exp(-x))`.
#[inline(always)]
pub(super) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// The hyperbolic tangent.
#[inline(always)]
pub(super) fn tanh(x: f32) -> f32 {
    let x = clamp(x, -7.905_311, 7.905_311);
    let x2 = x * x;
    let p = -2.760_768_4e-16;
    let p = p * x2 + 2.000_188e-13;
    let p = p * x2 - 8.604_672e-11;
    let p = p * x2 + 5.122_297_3e-8;
    let p = p * x2 + 1.485_722_35e-5;
    let p = p * x2 + 6.372_619_5e-4;
    let p = p * x2 + 4.893_524_6e-3;
    let q = 1.198_258_4e-6;
    let q = q * x2 + 1.185_347_1e-4;
    let q = q * x2 + 2.268_434_7e-3;
    let q = q * x2 + 4.893_525e-3;
    x * p / q
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points from -30 to 30, dense near zero.
    fn grid() -> impl Iterator<Item = f32> {
        let wide = (-3000..=3000).map(|i| i as f32 * 0.01);
        let small = (-1000..=1000).map(|i| i as f32 * 1e-6);
        wide.chain(small)
            .chain([-100.0, -88.5, 88.5, 100.0, 1e-30, -1e-30])
    }

    #[test]
    fn sigmoid_is_within_a_few_ulps_of_f64() {
        for x in grid() {
            let exact = 1.0 / (1.0 + (-(x as f64)).exp());
            let got = sigmoid(x) as f64;
            let error = (got - exact).abs();
            assert!(
                error <= 3e-7 * exact || error < 1e-37,
                "sigmoid({x}) = {got}, exact {exact}"
            );
        }
        assert_eq!(sigmoid(0.0), 0.5);
        assert!(sigmoid(f32::NAN).is_nan());
    }

    #[test]
    fn tanh_is_within_a_few_ulps_of_f64() {
        for x in grid() {
            let exact = (x as f64).tanh();
            let got = tanh(x) as f64;
            let error = (got - exact).abs();
            assert!(
                error <= 3e-7 * exact.abs() || error < 1e-37,
                "tanh({x}) = {got}, exact {exact}"
            );
        }
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-50.0), -1.0);
        assert!(tanh(f32::NAN).is_nan());
    }
}
