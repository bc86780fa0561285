//! The environment transition (Sec. III): [`Scenario`] (config + the paper's presets),
//! `Sim::{reset, step}` and `BatchSim`.

pub mod scenario;

pub use scenario::{ActionType, GammaShape, PRESETS, RewardMode, Scenario, Task, TruthMap, Value};
