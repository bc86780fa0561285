//! A learned leaf value for the beam search ([`plan_horizon_leaves`](super::plan_horizon_leaves)):
//! the features of a final path's leaf (from the belief only, never the truth) and a small MLP
//! V(features) evaluated from exported weights (plain f64 loops, deterministic).
//!
//! | feature ([`LEAF_FEATURES`]) | meaning | unit |
//! |---|---|---|
//! | `steps_left` | (T - t - H)^+ / T: the share of the episode after the horizon | - |
//! | `p_connected` | Prob{connected} at the leaf's belief point (the current belief, Eq. 19) | - |
//! | `mean_db`, `sd_db` | the predicted SNR's mean and standard deviation there | dB |
//! | `robot_x`, `robot_y` | the leaf position q_H | m |
//! | `target_dx`, `target_dy`, `target_dist` | x^(t+H\|t) - q_H and its length | m |
//! | `sensing` | tr(Lambda^-1(q_H, x^(t+H\|t))) / tr_max | - |
//! | `leaf_trace_p` | tr J_H^-1 of the expected-information recursion along the path, `J_h = (A J_(h-1)^-1 A^T + Theta)^-1 + p_h Lambda_h^-1` (Eq. 16-18), J_0 = J_x(t\|t) | m^2 |
//! | `p_xx`, `p_yy`, `p_xy` | P_x(t\|t), the filter's covariance now | m^2 |
//!
//! V = `out_offset + out_scale * mlp((f - feature_mean) / feature_std)`, the MLP's hidden
//! layers tanh, its last layer linear with one output. The search adds V to each final path's
//! summed objective and takes the first control of the best sum ([`LeafContext`]).

use crate::error::{CoreError, Result, check_all_finite, check_finite};
use crate::geometry::Point;
use crate::tracking::Mat2;

/// The leaf features, in order (module docs).
pub const LEAF_FEATURES: [&str; N_LEAF_FEATURES] = [
    "steps_left",
    "p_connected",
    "mean_db",
    "sd_db",
    "robot_x",
    "robot_y",
    "target_dx",
    "target_dy",
    "target_dist",
    "sensing",
    "leaf_trace_p",
    "p_xx",
    "p_yy",
    "p_xy",
];

/// Number of leaf features.
pub const N_LEAF_FEATURES: usize = 14;

/// Largest layer width accepted (a "small" MLP; also bounds a file's allocation).
pub const MAX_WIDTH: usize = 1024;

/// Largest number of layers accepted.
pub const MAX_LAYERS: usize = 8;

/// One layer as given to [`LeafValue::new`]: (w row-major, n_out, n_in, b).
pub type LayerSpec = (Vec<f64>, usize, usize, Vec<f64>);

/// One dense layer: `out = w x + b`, `w` row-major (n_out x n_in).
#[derive(Debug, Clone, PartialEq)]
struct Layer {
    n_in: usize,
    n_out: usize,
    w: Vec<f64>,
    b: Vec<f64>,
}

/// A leaf value V(features) from exported weights (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct LeafValue {
    layers: Vec<Layer>,
    feature_mean: Vec<f64>,
    feature_std: Vec<f64>,
    out_scale: f64,
    out_offset: f64,
}

impl LeafValue {
    /// The value of `layers` (each `(w, n_out, n_in, b)`, `w` row-major n_out x n_in; the first
    /// layer's n_in = [`N_LEAF_FEATURES`], each next layer's n_in the previous n_out, the last
    /// n_out = 1), the feature normalisation (`feature_std` > 0) and the output's affine map.
    /// Every number must be finite. Errors name the parameter (`layers[i].weight`, ...).
    pub fn new(
        layers: Vec<LayerSpec>,
        feature_mean: Vec<f64>,
        feature_std: Vec<f64>,
        out_scale: f64,
        out_offset: f64,
    ) -> Result<Self> {
        if layers.is_empty() || layers.len() > MAX_LAYERS {
            return Err(CoreError::invalid(
                "layers",
                format!("must have 1..={MAX_LAYERS} layers, got {}", layers.len()),
            ));
        }
        let mut n_in = N_LEAF_FEATURES;
        let mut out = Vec::with_capacity(layers.len());
        let last = layers.len() - 1;
        for (i, (w, rows, cols, b)) in layers.into_iter().enumerate() {
            let want_out = if i == last { 1 } else { rows };
            if cols != n_in || rows != want_out || rows == 0 || rows > MAX_WIDTH || w.len() != rows * cols {
                return Err(CoreError::invalid(
                    format!("layers[{i}].weight"),
                    format!(
                        "must have shape ({}, {n_in}) (the last layer 1 output, at most {MAX_WIDTH} rows), got ({rows}, \
                         {cols}) with {} entries",
                        if i == last { "1".to_string() } else { "n".to_string() },
                        w.len()
                    ),
                ));
            }
            if b.len() != rows {
                return Err(CoreError::invalid(
                    format!("layers[{i}].bias"),
                    format!("must have {rows} entries, got {}", b.len()),
                ));
            }
            check_all_finite(&format!("layers[{i}].weight"), &w)?;
            check_all_finite(&format!("layers[{i}].bias"), &b)?;
            out.push(Layer { n_in: cols, n_out: rows, w, b });
            n_in = rows;
        }
        for (name, v) in [("feature_mean", &feature_mean), ("feature_std", &feature_std)] {
            if v.len() != N_LEAF_FEATURES {
                return Err(CoreError::invalid(name, format!("must have {N_LEAF_FEATURES} entries, got {}", v.len())));
            }
            check_all_finite(name, v)?;
        }
        if let Some(s) = feature_std.iter().find(|s| !(**s > 0.0)) {
            return Err(CoreError::invalid("feature_std", format!("must be > 0, got {s}")));
        }
        check_finite("out_scale", out_scale)?;
        check_finite("out_offset", out_offset)?;
        Ok(Self { layers: out, feature_mean, feature_std, out_scale, out_offset })
    }

    /// The constant value `c` (one layer of zero weights): it adds `c` to every path, so it
    /// changes no decision.
    pub fn constant(c: f64) -> Result<Self> {
        Self::new(
            vec![(vec![0.0; N_LEAF_FEATURES], 1, N_LEAF_FEATURES, vec![0.0])],
            vec![0.0; N_LEAF_FEATURES],
            vec![1.0; N_LEAF_FEATURES],
            1.0,
            c,
        )
    }

    /// The layers' (n_out, n_in).
    pub fn shapes(&self) -> Vec<(usize, usize)> {
        self.layers.iter().map(|l| (l.n_out, l.n_in)).collect()
    }

    /// V(features): normalise, the hidden layers with tanh, the last linear, then the affine
    /// output map. Entries are summed in index order (deterministic).
    pub fn eval(&self, features: &[f64; N_LEAF_FEATURES]) -> f64 {
        let mut x: Vec<f64> = features
            .iter()
            .zip(self.feature_mean.iter().zip(&self.feature_std))
            .map(|(f, (m, s))| (f - m) / s)
            .collect();
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            let mut y = Vec::with_capacity(l.n_out);
            for r in 0..l.n_out {
                let row = &l.w[r * l.n_in..(r + 1) * l.n_in];
                let mut acc = l.b[r];
                for (w, v) in row.iter().zip(&x) {
                    acc += w * v;
                }
                y.push(if i == last { acc } else { acc.tanh() });
            }
            x = y;
        }
        self.out_offset + self.out_scale * x[0]
    }
}

/// What the leaf features need beyond [`PlanContext`](super::PlanContext), and the value (if any).
#[derive(Debug, Clone, Copy)]
pub struct LeafContext<'a> {
    /// The value added to each final path's objective; `None`: the leaves are only reported.
    pub value: Option<&'a LeafValue>,
    /// P_x(t|t) [m^2].
    pub target_cov: Mat2,
    /// J_x(t|t) [m^-2] (the filter's information, Eq. 16).
    pub target_info: Mat2,
    /// Theta [m^2].
    pub process_cov: Mat2,
    /// Steps made so far, t.
    pub t: usize,
    /// Episode length T.
    pub max_steps: usize,
}

/// A final path of the beam search, in beam order (objective value descending).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leaf {
    /// Index of its first control in `candidate_controls`.
    pub first: usize,
    /// The first control u [m].
    pub u: [f64; 2],
    /// Its summed objective (what the search without a value ranks).
    pub value: f64,
    /// The features of its leaf ([`LEAF_FEATURES`]).
    pub features: [f64; N_LEAF_FEATURES],
    /// `value + V(features)` (`value` without a value).
    pub score: f64,
}

/// (A J^-1 A^T + Theta)^-1 + p Lambda^-1, the expected information one step on (Eq. 16-18).
pub(super) fn expected_info_step(a: &Mat2, theta: &Mat2, j: &Mat2, p: f64, lam_inv: &Mat2) -> Mat2 {
    add_scaled(&predicted_info(a, theta, j), lam_inv, p)
}

/// (A J^-1 A^T + Theta)^-1, the information one prediction step on (Eq. 16, first line) [m^-2].
pub(crate) fn predicted_info(a: &Mat2, theta: &Mat2, j: &Mat2) -> Mat2 {
    let p_prev = inv2(j);
    let ap = mul2(a, &p_prev);
    let mut pred = mul2(&ap, &[[a[0][0], a[1][0]], [a[0][1], a[1][1]]]);
    for (r, row) in pred.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v += theta[r][c];
        }
    }
    inv2(&pred)
}

/// `m + s b` of 2x2 matrices (an information plus `s` times an observation's, Eq. 17-18).
pub(crate) fn add_scaled(m: &Mat2, b: &Mat2, s: f64) -> Mat2 {
    [[m[0][0] + s * b[0][0], m[0][1] + s * b[0][1]], [m[1][0] + s * b[1][0], m[1][1] + s * b[1][1]]]
}

/// tr M^-1 of a 2x2 matrix, `tr M / det M` [m^2 for an information].
pub(crate) fn trace_inv2(m: &Mat2) -> f64 {
    (m[0][0] + m[1][1]) / (m[0][0] * m[1][1] - m[0][1] * m[1][0])
}

fn inv2(m: &Mat2) -> Mat2 {
    let d = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    [[m[1][1] / d, -m[0][1] / d], [-m[1][0] / d, m[0][0] / d]]
}

fn mul2(a: &Mat2, b: &Mat2) -> Mat2 {
    let mut out = [[0.0; 2]; 2];
    for r in 0..2 {
        for c in 0..2 {
            out[r][c] = a[r][0] * b[0][c] + a[r][1] * b[1][c];
        }
    }
    out
}

/// The leaf features of a final path ending at `q` with target prediction `x` (module docs).
#[allow(clippy::too_many_arguments)]
pub(super) fn leaf_features(
    leaf: &LeafContext<'_>,
    horizon: usize,
    q: Point,
    x: Point,
    p_connected: f64,
    mean_db: f64,
    var_db2: f64,
    sensing: f64,
    info: &Mat2,
) -> [f64; N_LEAF_FEATURES] {
    let t_max = leaf.max_steps.max(1) as f64;
    let left = leaf.max_steps.saturating_sub(leaf.t + horizon) as f64;
    let (dx, dy) = (x[0] - q[0], x[1] - q[1]);
    let p = &leaf.target_cov;
    [
        left / t_max,
        p_connected,
        mean_db,
        var_db2.max(0.0).sqrt(),
        q[0],
        q[1],
        dx,
        dy,
        dx.hypot(dy),
        sensing,
        trace_inv2(info),
        p[0][0],
        p[1][1],
        p[0][1],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> LeafValue {
        let w1: Vec<f64> = (0..3 * N_LEAF_FEATURES).map(|i| ((i * 7 % 11) as f64 - 5.0) / 9.0).collect();
        let w2 = vec![0.5, -1.25, 0.75];
        let mean: Vec<f64> = (0..N_LEAF_FEATURES).map(|i| i as f64 * 0.1).collect();
        let std: Vec<f64> = (0..N_LEAF_FEATURES).map(|i| 1.0 + i as f64 * 0.2).collect();
        LeafValue::new(
            vec![(w1, 3, N_LEAF_FEATURES, vec![0.1, -0.2, 0.3]), (w2, 1, 3, vec![0.05])],
            mean,
            std,
            -2.0,
            0.5,
        )
        .unwrap()
    }

    #[test]
    fn the_mlp_is_its_formula() {
        let v = small();
        let f: [f64; N_LEAF_FEATURES] = std::array::from_fn(|i| (i as f64).sin() * 3.0);
        let x: Vec<f64> = (0..N_LEAF_FEATURES).map(|i| (f[i] - i as f64 * 0.1) / (1.0 + i as f64 * 0.2)).collect();
        let b1 = [0.1, -0.2, 0.3];
        let h: Vec<f64> = (0..3)
            .map(|r| {
                let s: f64 = (0..N_LEAF_FEATURES)
                    .map(|c| ((((r * N_LEAF_FEATURES + c) * 7 % 11) as f64 - 5.0) / 9.0) * x[c])
                    .sum();
                (s + b1[r]).tanh()
            })
            .collect();
        let out = 0.5 * h[0] - 1.25 * h[1] + 0.75 * h[2] + 0.05;
        approx::assert_relative_eq!(v.eval(&f), 0.5 - 2.0 * out, max_relative = 1e-13);
        assert_eq!(LeafValue::constant(3.5).unwrap().eval(&f), 3.5);
    }

    #[test]
    fn bad_weights_name_their_parameter() {
        let n = N_LEAF_FEATURES;
        let ok = || (vec![0.0; n], vec![1.0; n]);
        let cases: Vec<(Vec<LayerSpec>, &str)> = vec![
            (vec![], "layers"),
            (vec![(vec![0.0; n - 1], 1, n - 1, vec![0.0])], "layers[0].weight"),
            (vec![(vec![0.0; 2 * n], 2, n, vec![0.0; 2])], "layers[0].weight"),
            (vec![(vec![0.0; n], 1, n, vec![0.0; 2])], "layers[0].bias"),
            (vec![(vec![f64::NAN; n], 1, n, vec![0.0])], "layers[0].weight"),
            (vec![(vec![0.0; 2 * n], 2, n, vec![0.0; 2]), (vec![0.0; 3], 1, 3, vec![0.0])], "layers[1].weight"),
        ];
        for (layers, name) in cases {
            let (m, s) = ok();
            let e = LeafValue::new(layers, m, s, 1.0, 0.0).unwrap_err();
            assert!(matches!(&e, CoreError::InvalidParameter { name: got, .. } if got == name), "{e}");
        }
        let layer = || vec![(vec![0.0; n], 1, n, vec![0.0])];
        let e = LeafValue::new(layer(), vec![0.0; n], vec![0.0; n], 1.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("feature_std"), "{e}");
        let e = LeafValue::new(layer(), vec![0.0; 3], vec![1.0; n], 1.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("feature_mean"), "{e}");
        let e = LeafValue::new(layer(), vec![0.0; n], vec![1.0; n], f64::INFINITY, 0.0).unwrap_err();
        assert!(e.to_string().contains("out_scale"), "{e}");
    }
}
