//! Monte-Carlo checks of the channel simulator (Eq. 1-2) against its closed forms.
//!
//! Every tolerance is Z_TOL = 5 standard errors, and every standard error is estimated from
//! i.i.d. replicates: one statistic per independent field (the pairs of cells inside a field are
//! correlated, the fields are not: each `sample_pair` gives two independent fields, and
//! successive draws are independent), or one per i.i.d. multipath draw. With ~100 checks at
//! 5 sigma the chance of a false failure is ~1e-4, and the seeds are fixed, so the outcome is
//! deterministic. ~2 s with `--release`, ~30 s in a debug build.

use commaware_core::channel::{self, ChannelParams, Fading, ShadowingSampler, correlation};
use commaware_core::geometry::Workspace;
use commaware_core::linalg::Cholesky;
use commaware_core::rng::{self, Stream};
use rand::rngs::ChaCha8Rng;

const Z_TOL: f64 = 5.0;

/// Mean and standard error of i.i.d. replicates.
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn assert_within(what: &str, got: (f64, f64), want: f64) {
    let (m, se) = got;
    assert!((m - want).abs() <= Z_TOL * se, "{what}: {m} +- {se} (SE), expected {want}: {:.1} SE off", (m - want) / se);
}

/// `n_fields` independent shadowing fields.
fn fields(ws: &Workspace, alpha: f64, beta: f64, n_fields: usize, seed: u64) -> Vec<Vec<f64>> {
    let s = ShadowingSampler::new(ws, alpha, beta).unwrap();
    eprintln!("grid {} x {}, beta {beta} m: embedding {:?}", ws.ny(), ws.nx(), s.embedding_shape());
    let mut rng: ChaCha8Rng = rng::stream(seed, Stream::Field);
    let mut out = Vec::with_capacity(n_fields);
    while out.len() < n_fields {
        let (a, b) = s.sample_pair(&mut rng);
        out.push(a);
        out.push(b);
    }
    out
}

/// Per-field average of xi(c) xi(c + lag) over all cells c with c + lag on the grid.
fn lag_product(ws: &Workspace, f: &[f64], (lx, ly): (isize, isize)) -> f64 {
    let (nx, ny) = (ws.nx() as isize, ws.ny() as isize);
    let (mut acc, mut n) = (0.0, 0usize);
    for y in 0..ny {
        for x in 0..nx {
            let (x2, y2) = (x + lx, y + ly);
            if (0..nx).contains(&x2) && (0..ny).contains(&y2) {
                acc += f[(y * nx + x) as usize] * f[(y2 * nx + x2) as usize];
                n += 1;
            }
        }
    }
    acc / n as f64
}

/// The empirical covariance at each lag matches alpha e^{-d / beta} within 5 SE, and the
/// field has zero mean.
fn check_lags(ws: &Workspace, alpha: f64, beta: f64, n_fields: usize, lags: &[(isize, isize)], seed: u64) {
    let fs = fields(ws, alpha, beta, n_fields, seed);
    let means: Vec<f64> = fs.iter().map(|f| f.iter().sum::<f64>() / f.len() as f64).collect();
    assert_within("field mean", mean_se(&means), 0.0);
    for &lag in lags {
        let stats: Vec<f64> = fs.iter().map(|f| lag_product(ws, f, lag)).collect();
        let d = (lag.0 as f64 * ws.dx()).hypot(lag.1 as f64 * ws.dy());
        assert_within(
            &format!("covariance at lag {lag:?} (d = {d:.3} m)"),
            mean_se(&stats),
            alpha * correlation(d, beta),
        );
    }
}

const LAGS: [(isize, isize); 9] = [(0, 0), (1, 0), (0, 1), (1, 1), (1, -1), (2, 0), (0, 3), (3, 2), (-2, 1)];

#[test]
fn shadowing_covariance_on_non_square_cells() {
    // 24 x 16 cells of 1 m x 0.5 m (24 m x 8 m), beta = 4 m.
    let ws = Workspace::with_cells((0.0, 24.0), (0.0, 8.0), 24, 16, &[]).unwrap();
    let mut lags = LAGS.to_vec();
    lags.extend([(8, 0), (0, 12), (6, 8)]);
    check_lags(&ws, 4.0, 4.0, 4000, &lags, 1);
}

#[test]
fn shadowing_covariance_workspace_smaller_than_beta() {
    // 6 m x 6 m in 1 m cells with beta = 10 m: the embedding must be padded (80 x 80).
    let ws = Workspace::new((0.0, 6.0), (0.0, 6.0), 1.0, &[]).unwrap();
    let mut lags = LAGS.to_vec();
    lags.extend([(5, 0), (5, 5), (-5, 5)]);
    check_lags(&ws, 2.0, 10.0, 3000, &lags, 2);
}

#[test]
fn shadowing_covariance_workspace_larger_than_beta() {
    // 40 m x 32 m in 1 m cells with beta = 3 m: correlation has died out at the far lags.
    let ws = Workspace::new((0.0, 40.0), (0.0, 32.0), 1.0, &[]).unwrap();
    let mut lags = LAGS.to_vec();
    lags.extend([(10, 0), (0, 20), (25, 25)]);
    check_lags(&ws, 4.0, 3.0, 1000, &lags, 3);
}

/// Whitening by the exact covariance's Cholesky factor (an independent, dense O(N^3) path)
/// must give i.i.d. standard normals: mean square 1, neighbouring products 0.
#[test]
fn shadowing_whitens_to_white_noise() {
    let ws = Workspace::with_cells((0.0, 6.0), (0.0, 3.0), 12, 8, &[]).unwrap();
    let (alpha, beta) = (3.0, 2.0);
    let pts = ws.grid_points();
    let n = pts.len();
    let chol =
        Cholesky::from_fn(n, |i, j| alpha * correlation((pts[i][0] - pts[j][0]).hypot(pts[i][1] - pts[j][1]), beta))
            .unwrap();
    let fs = fields(&ws, alpha, beta, 4000, 4);
    let (mut sq, mut nb) = (Vec::new(), Vec::new());
    for mut z in fs {
        chol.solve_lower_in_place(&mut z);
        sq.push(z.iter().map(|v| v * v).sum::<f64>() / n as f64);
        nb.push(z.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n - 1) as f64);
    }
    assert_within("whitened mean square", mean_se(&sq), 1.0);
    assert_within("whitened neighbour product", mean_se(&nb), 0.0);
}

/// Sample moments of the power (mean 1, known second moment) and of its dB value (db_mean,
/// db_variance; the SE of a sample variance is sqrt((m4 - s^4) / n)).
fn check_fading(f: Fading, second_moment: f64, seed: u64) {
    let n = 400_000usize;
    let mut rng: ChaCha8Rng = rng::stream(seed, Stream::Multipath);
    let y: Vec<f64> = (0..n).map(|_| f.sample_power(&mut rng)).collect();
    assert_within(&format!("{f:?} power mean"), mean_se(&y), 1.0);
    let y2: Vec<f64> = y.iter().map(|v| v * v).collect();
    assert_within(&format!("{f:?} power second moment"), mean_se(&y2), second_moment);
    let db: Vec<f64> = y.iter().map(|v| 10.0 * v.log10()).collect();
    let (m, se) = mean_se(&db);
    assert_within(&format!("{f:?} dB mean"), (m, se), f.db_mean());
    let nf = n as f64;
    let s2 = db.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (nf - 1.0);
    let m4 = db.iter().map(|v| (v - m).powi(4)).sum::<f64>() / nf;
    assert_within(&format!("{f:?} dB variance"), (s2, ((m4 - s2 * s2) / nf).sqrt()), f.db_variance());
}

#[test]
fn rician_power_moments() {
    for (i, k) in [0.0, 1.0, 5.0, 30.0].into_iter().enumerate() {
        // E|h|^4 = (K^2 + 4K + 2) / (K + 1)^2 for unit-mean Rician power.
        check_fading(Fading::Rician { k }, (k * k + 4.0 * k + 2.0) / (k + 1.0).powi(2), 10 + i as u64);
    }
}

#[test]
fn nakagami_power_moments() {
    for (i, m) in [0.5, 1.0, 2.5].into_iter().enumerate() {
        // Gamma(m, 1/m): E Y^2 = 1 + 1/m.
        check_fading(Fading::Nakagami { m }, 1.0 + 1.0 / m, 20 + i as u64);
    }
}

/// The simulated map's multipath term is zero-mean with variance sigma_omega^2, uncorrelated
/// between neighbouring cells, and its shadowing has variance alpha.
#[test]
fn simulated_map_components() {
    let ws = Workspace::new((0.0, 20.0), (0.0, 20.0), 0.5, &[]).unwrap();
    let p = ChannelParams::DEFAULT;
    let (mut om, mut om_nb, mut xi2) = (Vec::new(), Vec::new(), Vec::new());
    for seed in 0..40 {
        let m = channel::simulate(&ws, [30.0, 30.0], &p, seed).unwrap();
        om.extend_from_slice(m.multipath_db());
        om_nb.extend(m.multipath_db().windows(2).map(|w| w[0] * w[1]));
        xi2.push(m.shadowing_db().iter().map(|v| v * v).sum::<f64>() / ws.n_cells() as f64);
    }
    assert_within("omega mean", mean_se(&om), 0.0);
    let om2: Vec<f64> = om.iter().map(|v| v * v).collect();
    assert_within("omega variance", mean_se(&om2), p.fading.db_variance());
    // Neighbour products share a cell, so they are not independent: use every other one.
    let nb: Vec<f64> = om_nb.iter().step_by(2).copied().collect();
    assert_within("omega neighbour product", mean_se(&nb), 0.0);
    assert_within("xi mean square", mean_se(&xi2), p.alpha_db2);
}
