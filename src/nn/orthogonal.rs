//! Random orthogonal matrices (Saxe et al. 2014), uniform (Haar) over the matrices with
//! orthonormal rows or columns: the LSTM's recurrent kernel (Keras's `Orthogonal`) and the
//! dense layers of [`Dense::orthogonal`](super::Dense::orthogonal) (Stable-Baselines3's
//! `ortho_init`) draw them.

use candle_core::{Error, Result};
use rand::Rng;
use rand_distr::StandardNormal;

/// A `rows x cols` matrix (row-major) drawn as Keras's `Orthogonal` initialiser and PyTorch's
/// `nn.init.orthogonal_` (gain 1) draw it: the `Q` factor of the QR decomposition of a
/// standard-normal matrix, taken tall (`max x min`) and transposed when `rows < cols`, so that
/// the rows (wide case) or the columns (tall case) are orthonormal.
///
/// Written here because no crate in our dependency tree offers a QR decomposition. The
/// factorisation is modified Gram-Schmidt, run twice per column ("twice is enough": the
/// second pass removes the rounding the first one leaves). Keras and PyTorch multiply `Q` by
/// the signs of `R`'s diagonal to make the decomposition unique; Gram-Schmidt's diagonal (the
/// norms it divides by) is positive already, so it yields that same `Q`.
pub(crate) fn orthogonal(rng: &mut impl Rng, rows: usize, cols: usize) -> Result<Vec<f64>> {
    let (long, short) = (rows.max(cols), rows.min(cols));
    // `short` columns of length `long`, each stored contiguously.
    let mut q: Vec<f64> = (0..long * short)
        .map(|_| rng.sample::<f64, _>(StandardNormal))
        .collect();
    for j in 0..short {
        let (done, rest) = q.split_at_mut(j * long);
        let column = &mut rest[..long];
        for _pass in 0..2 {
            for earlier in done.chunks_exact(long) {
                let projection: f64 = earlier.iter().zip(&*column).map(|(a, b)| a * b).sum();
                for (c, e) in column.iter_mut().zip(earlier) {
                    *c -= projection * e;
                }
            }
        }
        let norm = column.iter().map(|c| c * c).sum::<f64>().sqrt();
        if norm < 1e-12 {
            return Err(Error::Msg(
                "orthogonal init: degenerate random matrix".into(),
            ));
        }
        column.iter_mut().for_each(|c| *c /= norm);
    }
    if rows < cols {
        // The wide matrix is Q^T: its rows are the columns of Q, as stored.
        return Ok(q);
    }
    // The tall matrix is Q itself: transpose the column storage into rows.
    let mut out = vec![0.0; rows * cols];
    for (j, column) in q.chunks_exact(long).enumerate() {
        for (i, &v) in column.iter().enumerate() {
            out[i * cols + j] = v;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn tall_wide_and_square_matrices_are_orthonormal() {
        for (rows, cols) in [(9, 4), (4, 9), (17, 64), (64, 64), (64, 1), (1, 6)] {
            let q = orthogonal(&mut ChaCha8Rng::seed_from_u64(11), rows, cols).unwrap();
            assert_eq!(q.len(), rows * cols);
            let at = |r: usize, c: usize| q[r * cols + c];
            // The shorter side's vectors: columns of a tall matrix, rows of a wide one.
            let (long, short) = (rows.max(cols), rows.min(cols));
            let entry = |v: usize, l: usize| if rows >= cols { at(l, v) } else { at(v, l) };
            for a in 0..short {
                for b in 0..short {
                    let dot: f64 = (0..long).map(|l| entry(a, l) * entry(b, l)).sum();
                    let want = if a == b { 1.0 } else { 0.0 };
                    assert_abs_diff_eq!(dot, want, epsilon = 1e-12);
                }
            }
        }
    }

    #[test]
    fn the_draw_is_the_seeds_and_its_entries_spread_as_a_haar_matrix() {
        let draw = |seed| orthogonal(&mut ChaCha8Rng::seed_from_u64(seed), 256, 64).unwrap();
        assert_eq!(draw(5), draw(5));
        assert_ne!(draw(5), draw(6));
        // An entry of a Haar-random 256 x 64 matrix with orthonormal columns has mean 0 and
        // fourth moment 3 / (256 * 258), that of a Gaussian of variance 1 / 256 (uniform
        // draws orthonormalised would give about 1.8 / 256^2). Over 16,384 entries the
        // sample's fourth moment is within 3% (one standard error) of it; 10% is allowed. The
        // mean's standard error is (1 / 16) / 128 = 4.9e-4.
        let m = draw(5);
        let mean = m.iter().sum::<f64>() / m.len() as f64;
        let fourth = m.iter().map(|x| x.powi(4)).sum::<f64>() / m.len() as f64;
        assert!(mean.abs() < 2e-3, "mean {mean}");
        let want = 3.0 / (256.0 * 258.0);
        assert!(
            (fourth / want - 1.0).abs() < 0.1,
            "fourth moment {fourth}, want {want}"
        );
    }
}
