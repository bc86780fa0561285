//! commaware-core: channel learning and communication-aware motion planning.
//!
//! All numerical work of commaware lives here (pure Rust, no Python). Each module is one
//! concept of the paper "Channel Learning and Communication-Aware Motion Planning in Mobile
//! Networks" (equations Eq. 1-21); dependencies point down this list only:
//!
//! | module | paper |
//! |---|---|
//! | [`error`] | typed errors |
//! | [`geometry`] | Sec. II: workspace W, obstacles O, free space W_f, grids |
//! | [`rng`] | deterministic ChaCha8 streams derived from one seed |
//! | [`special`] | digamma, trigamma, E1, I0: multipath statistics |
//! | [`channel`] | Eq. 1-2: path loss, shadowing, multipath, the simulator |
//! | [`estimation`] | Eq. 3-6: theta, alpha, beta, base-station position |
//! | [`prediction`] | Eq. 7-11: the incremental kriging predictor |
//! | [`tracking`] | Eq. 14-18: sensing model, Kalman filter over a packet-dropping link |
//! | [`planning`] | Eq. 12-13, 19-21: objectives, the greedy, receding-horizon and lawnmower planners |
//! | [`sim`] | Sec. III: the environment transition |
//! | [`team`] | Sec. II-B's mobile network: N robots over one base station's belief |
//!
//! [`linalg`] (the growable Cholesky factor) and [`simd`] (run-time CPU dispatch of the hot
//! loops, bit-identical on every CPU) are infrastructure below them.

pub mod channel;
pub mod error;
pub mod estimation;
pub mod geometry;
pub mod linalg;
pub mod planning;
pub mod prediction;
pub mod rng;
pub mod sim;
pub mod simd;
pub mod special;
pub mod team;
pub mod tracking;

pub use error::{CoreError, Result};
