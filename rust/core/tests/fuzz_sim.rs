//! A fuzz driver (proptest; cargo fuzz needs a nightly toolchain) over scenario construction
//! and step inputs: random `Scenario::with_overrides` key/value sets (valid keys, misspelt
//! ones, right and wrong types, NaN, inf, huge and tiny numbers), then, for the scenarios that
//! validate and are small enough to run, a reset and steps with random actions (non-finite and
//! out-of-range ones included) and random `planner_action` names and options.
//!
//! The property: every input is accepted with finite outputs inside the declared bounds, or
//! rejected with a `CoreError` (an `InvalidParameter` must name a key or argument). A panic
//! fails the test. Budget: `PROPTEST_CASES` (default [`DEFAULT_CASES`], about 12 s in the
//! debug profile of `make test-rust`). Found cases are pinned below as named `#[test]`s; the
//! proptest regression file beside this one replays the failures proptest saved. A longer run:
//! `PROPTEST_CASES=20000 cargo test --release -p commaware-core --test fuzz_sim` (~75 s);
//! `FUZZ_STATS=1` prints each case's verdict (accepted / the rejection) to stderr.

use commaware_core::CoreError;
use commaware_core::planning::HorizonConfig;
use commaware_core::sim::{Action, ActionType, Info, Observation, Scenario, Sim, Value};
use proptest::prelude::*;

/// Cases of each property when `PROPTEST_CASES` is unset.
const DEFAULT_CASES: u32 = 256;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(DEFAULT_CASES)
}

/// Numbers that break code: non-finite, signed zeros, extremes, and a few ordinary ones.
fn nasty_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE),
        Just(1e-300),
        Just(1e-12),
        Just(1e300),
        Just(f64::MAX),
        Just(-1.0),
        Just(0.5),
        Just(1.0),
        Just(2.0),
        -1e3..1e3f64,
    ]
}

/// A value of any type (what a Python keyword can carry).
fn any_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::None),
        any::<bool>().prop_map(Value::Bool),
        prop_oneof![Just(i64::MIN), Just(-1i64), Just(0i64), Just(1i64), Just(3i64), Just(i64::MAX), -5i64..300]
            .prop_map(Value::Int),
        nasty_f64().prop_map(Value::Float),
        prop_oneof![
            Just(String::new()),
            Just("none".to_owned()),
            Just("rician".to_owned()),
            Just("discrete".to_owned()),
            Just("step".to_owned()),
            Just("neg_trace_p".to_owned()),
            "[a-z_]{0,12}",
        ]
        .prop_map(Value::Str),
    ];
    leaf.prop_recursive(2, 12, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner, 0..5).prop_map(Value::List),
            (0usize..4, 0usize..4, prop::collection::vec(nasty_f64(), 16)).prop_map(|(a, b, d)| {
                let n = a * b;
                Value::Array { shape: vec![a, b], data: d[..n.min(16)].to_vec() }
            }),
        ]
    })
}

fn floats(v: &[f64]) -> Value {
    Value::List(v.iter().map(|x| Value::Float(*x)).collect())
}

/// A plausible value for `key`, drawn near the valid range but reaching past it on both sides,
/// so that the checks of `Scenario::validated` and the simulator are both exercised.
fn plausible(key: &'static str) -> BoxedStrategy<Value> {
    let f =
        |lo: f64, hi: f64| prop_oneof![3 => (lo..hi).prop_map(Value::Float), 1 => nasty_f64().prop_map(Value::Float)];
    let n = |lo: i64, hi: i64| prop_oneof![3 => (lo..hi).prop_map(Value::Int), 1 => (-2i64..3).prop_map(Value::Int)];
    let pt = |lo: f64, hi: f64| {
        prop_oneof![
            4 => (lo..hi, lo..hi).prop_map(|(a, b)| floats(&[a, b])),
            1 => (nasty_f64(), nasty_f64()).prop_map(|(a, b)| floats(&[a, b])),
        ]
    };
    let mat = || {
        prop_oneof![
            (0.01..2.0f64, -0.5..0.5f64, 0.01..2.0f64).prop_map(|(a, b, d)| floats(&[a, b, b, d])),
            prop::collection::vec(nasty_f64(), 4).prop_map(|v| floats(&v)),
        ]
    };
    match key {
        "task" => prop::sample::select(vec!["channel_learning", "target_tracking", "comm_aware", "x"])
            .prop_map(|s| Value::Str(s.into()))
            .boxed(),
        "x" | "y" => prop_oneof![
            Just(floats(&[0.0, 8.0])),
            Just(floats(&[-4.0, 4.0])),
            Just(floats(&[0.0, 1.0])),
            Just(floats(&[3.0, 3.0])),
            Just(floats(&[5.0, 0.0])),
            (nasty_f64(), nasty_f64()).prop_map(|(a, b)| floats(&[a, b])),
        ]
        .boxed(),
        "resolution" => prop_oneof![
            Just(Value::Float(0.5)),
            Just(Value::Float(0.25)),
            Just(Value::Float(1.0)),
            Just(Value::Float(1e-7)),
            nasty_f64().prop_map(Value::Float)
        ]
        .boxed(),
        "obstacles" => prop_oneof![
            Just(Value::List(vec![])),
            // covering the whole workspace / the start
            Just(Value::List(vec![floats(&[-100.0, -100.0, 100.0, 100.0])])),
            Just(Value::List(vec![floats(&[0.0, 0.0, 4.0, 4.0])])),
            prop::collection::vec(
                (-5.0..10.0f64, -5.0..10.0f64, 0.0..6.0f64, 0.0..6.0f64).prop_map(|(x, y, w, h)| floats(&[
                    x,
                    y,
                    x + w,
                    y + h
                ])),
                0..3
            )
            .prop_map(Value::List),
            any_value(),
        ]
        .boxed(),
        "map_shape" => prop_oneof![
            (2i64..12, 2i64..12).prop_map(|(h, w)| Value::List(vec![Value::Int(h), Value::Int(w)])),
            n(0, 300),
            Just(Value::List(vec![Value::Int(100_000), Value::Int(100_000)])),
        ]
        .boxed(),
        "base_station" => prop_oneof![
            pt(-20.0, 30.0),
            Just(floats(&[0.25, 0.25])), // a cell centre of the default grid
            Just(floats(&[4.0, 4.0])),
            Just(floats(&[0.0, 0.0])),
        ]
        .boxed(),
        "k_db" => f(-80.0, 0.0).boxed(),
        "n_pl" => f(0.0, 6.0).boxed(),
        "alpha" | "beta" => prop_oneof![f(1e-9, 50.0), Just(Value::Float(1e-12)), Just(Value::Float(1e12))].boxed(),
        "fading" => prop::sample::select(vec!["none", "rician", "nakagami", "rayleigh"])
            .prop_map(|s| Value::Str(s.into()))
            .boxed(),
        "rician_k" | "nakagami_m" => {
            prop_oneof![f(0.0, 20.0), Just(Value::Float(1e-12)), Just(Value::Float(1e12)), Just(Value::Float(0.5))]
                .boxed()
        }
        "threshold_db" => f(-120.0, 0.0).boxed(),
        "prior_fraction" => f(0.0, 0.2).boxed(),
        "u_max" | "gamma" | "gamma_final" => f(0.0, 5.0).boxed(),
        "action_type" => {
            prop::sample::select(vec!["continuous", "discrete"]).prop_map(|s| Value::Str(s.into())).boxed()
        }
        "n_headings" | "n_speeds" | "planner_headings" | "planner_radii" => n(0, 9).boxed(),
        "max_episode_steps" => prop_oneof![n(1, 20), Just(Value::Int(i64::MAX)), Just(Value::Int(1 << 40))].boxed(),
        "refit_every" => n(0, 4).boxed(),
        "noise_var" => prop_oneof![Just(Value::None), f(0.0, 10.0)].boxed(),
        "estimate_theta" | "estimate_alpha" | "estimate_beta" | "planner_refine" => {
            any::<bool>().prop_map(Value::Bool).boxed()
        }
        "eta" | "eps" | "rho" | "r_s" => f(0.0, 10.0).boxed(),
        "target_a" => prop_oneof![Just(floats(&[1.0, 0.0, 0.0, 1.0])), mat()].boxed(),
        "process_cov" | "target_p0" => mat().boxed(),
        "target_x0" | "robot_start" => prop_oneof![pt(-2.0, 10.0), Just(Value::None)].boxed(),
        "reward_mode" => prop::sample::select(vec!["expected", "realized", "neg_trace_p", "best"])
            .prop_map(|s| Value::Str(s.into()))
            .boxed(),
        "gamma_schedule" => prop::sample::select(vec!["constant", "exponential", "step", "cosine"])
            .prop_map(|s| Value::Str(s.into()))
            .boxed(),
        "gamma_decay" => f(0.0, 1.2).boxed(),
        "gamma_switch" => n(0, 10).boxed(),
        "truth_snr_db" => prop_oneof![
            Just(Value::None),
            (2usize..6, 2usize..6, prop::collection::vec(-90.0..-20.0f64, 36))
                .prop_map(|(a, b, d)| Value::Array { shape: vec![a, b], data: d[..a * b].to_vec() }),
            prop::collection::vec(nasty_f64(), 4).prop_map(|d| Value::Array { shape: vec![2, 2], data: d }),
        ]
        .boxed(),
        _ => any_value().boxed(),
    }
}

/// A key: mostly valid, sometimes misspelt or unknown.
fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => prop::sample::select(Scenario::KEYS.to_vec()).prop_map(str::to_owned),
        1 => prop::sample::select(Scenario::KEYS.to_vec()).prop_map(|k| format!("{k}_")),
        1 => "[a-z]{1,10}",
    ]
}

/// Overrides: (key, value), the value plausible for the key or of any type.
fn overrides() -> impl Strategy<Value = Vec<(String, Value)>> {
    let pair = key().prop_flat_map(|k| {
        let v = match Scenario::KEYS.iter().find(|x| **x == k) {
            Some(known) => prop_oneof![4 => plausible(known), 1 => any_value()].boxed(),
            None => any_value().boxed(),
        };
        (Just(k), v)
    });
    prop::collection::vec(pair, 0..7)
}

/// Small by construction: a preset shrunk to an 8 m x 8 m workspace with 0.5 m cells and a
/// 6 x 6 belief map, so that the random overrides decide what is extreme.
fn base() -> Vec<(String, Value)> {
    vec![
        ("x".into(), floats(&[0.0, 8.0])),
        ("y".into(), floats(&[0.0, 8.0])),
        ("resolution".into(), Value::Float(0.5)),
        ("map_shape".into(), Value::List(vec![Value::Int(6), Value::Int(6)])),
        ("base_station".into(), floats(&[10.1, 10.2])),
        ("target_x0".into(), floats(&[4.0, 4.0])),
        ("prior_fraction".into(), Value::Float(0.05)),
        ("max_episode_steps".into(), Value::Int(12)),
        ("planner_headings".into(), Value::Int(6)),
        ("planner_radii".into(), Value::Int(2)),
    ]
}

/// An error must be a named rejection; returns the error's text for diagnostics.
fn check_error(what: &str, e: &CoreError) {
    if let CoreError::InvalidParameter { name, reason } = e {
        assert!(!name.is_empty() && !reason.is_empty(), "{what}: unnamed error {e:?}");
    }
}

fn check_obs(sim: &Sim, obs: &Observation) {
    let bounds = sim.observation_bounds();
    let mut entries: Vec<(&str, Vec<f32>)> = vec![("maps", obs.maps.clone()), ("robot", obs.robot.to_vec())];
    if let Some(t) = obs.target {
        entries.push(("target", t.to_vec()));
    }
    entries.push(("time", obs.time.to_vec()));
    if let Some(g) = obs.gamma {
        entries.push(("gamma", g.to_vec()));
    }
    assert_eq!(
        entries.len(),
        bounds.len(),
        "observation entries {:?}",
        bounds.iter().map(|b| b.name).collect::<Vec<_>>()
    );
    for ((name, v), b) in entries.iter().zip(&bounds) {
        assert_eq!(*name, b.name);
        assert_eq!(v.len(), b.low.len(), "{name}: length");
        for (i, x) in v.iter().enumerate() {
            assert!(
                x.is_finite() && *x >= b.low[i] && *x <= b.high[i],
                "{name}[{i}] = {x} outside [{}, {}]",
                b.low[i],
                b.high[i]
            );
        }
    }
}

fn check_info(info: &Info) {
    for (name, v) in [
        ("trace_p", info.trace_p),
        ("expected_innovation", info.expected_innovation),
        ("realized_innovation", info.realized_innovation),
        ("p_connect", info.p_connect),
        ("anmse", info.anmse),
        ("anmse_realized", info.anmse_realized),
        ("prediction_mse", info.prediction_mse),
    ] {
        assert!(v.is_finite(), "info[{name}] = {v}");
    }
    assert!((0.0..=1.0).contains(&info.p_connect), "p_connect {}", info.p_connect);
}

/// Whether the validated scenario is small enough to run in a fuzz case.
fn small(s: &Scenario) -> bool {
    let ws = s.truth_workspace().unwrap();
    let k = s.n_prior().unwrap();
    ws.n_cells() <= 4096
        && k <= 400
        && s.map_shape.0 * s.map_shape.1 <= 400
        && s.planner_headings * s.planner_radii <= 64
}

#[derive(Debug, Clone)]
enum Input {
    Continuous(f64, f64),
    Discrete(i64),
    Planner(String, Option<f64>, usize, usize),
}

fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        4 => (-2.0..2.0f64, -2.0..2.0f64).prop_map(|(a, b)| Input::Continuous(a, b)),
        1 => (nasty_f64(), nasty_f64()).prop_map(|(a, b)| Input::Continuous(a, b)),
        2 => prop_oneof![-2i64..40, Just(i64::MAX), Just(i64::MIN)].prop_map(Input::Discrete),
        2 => (
            prop::sample::select(vec!["chnl", "tgt", "tot", "unaware", "chnl_optimal", "best", ""]),
            prop_oneof![Just(None), nasty_f64().prop_map(Some), (0.0..3.0f64).prop_map(Some)],
            0usize..4,
            0usize..4,
        )
            .prop_map(|(o, g, h, b)| Input::Planner(o.to_owned(), g, h, b)),
    ]
}

/// Runs one fuzz case: build, and if it validates and is small, reset and apply the inputs.
fn run_case(over: &[(String, Value)], seed: u64, inputs: &[Input]) {
    let mut all = base();
    all.extend(over.iter().cloned());
    let built = Scenario::preset("paper_tracking").and_then(|s| s.with_overrides(all.clone()));
    let s = match built {
        Ok(s) => s,
        Err(e) => {
            if std::env::var("FUZZ_STATS").is_ok() {
                eprintln!("REJECT {e}");
            }
            return check_error("with_overrides", &e);
        }
    };
    if std::env::var("FUZZ_STATS").is_ok() {
        eprintln!("ACCEPT small={}", small(&s));
    }
    if !small(&s) {
        return;
    }
    let mut sim = match Sim::new(s) {
        Ok(sim) => sim,
        Err(e) => return check_error("Sim::new", &e),
    };
    match sim.reset(seed) {
        Ok((obs, info)) => {
            check_obs(&sim, &obs);
            check_info(&info);
        }
        Err(e) => return check_error("reset", &e),
    }
    let discrete = sim.scenario().action_type == ActionType::Discrete;
    let n_actions = sim.scenario().n_discrete_actions() as i64;
    for inp in inputs {
        match inp {
            Input::Continuous(a, b) => {
                let valid = !discrete && a.is_finite() && b.is_finite();
                match sim.step(Action::Continuous([*a, *b])) {
                    Ok(st) => {
                        assert!(!discrete);
                        check_obs(&sim, &st.obs);
                        check_info(&st.info);
                        assert!(st.reward.is_finite(), "reward {}", st.reward);
                    }
                    Err(e) => {
                        assert!(!valid, "a valid action [{a}, {b}] failed: {e}");
                        check_error("step", &e);
                    }
                }
            }
            Input::Discrete(i) => {
                let valid = discrete && (0..n_actions).contains(i);
                match sim.step(Action::Discrete(*i)) {
                    Ok(st) => {
                        check_obs(&sim, &st.obs);
                        check_info(&st.info);
                        assert!(st.reward.is_finite(), "reward {}", st.reward);
                    }
                    Err(e) => {
                        assert!(!valid, "a valid action {i} failed: {e}");
                        check_error("step", &e);
                    }
                }
            }
            Input::Planner(name, gamma, h, b) => {
                let hz = HorizonConfig { horizon: *h, beam_width: *b };
                match hz.validated().and_then(|hz| sim.planner_action_horizon(name, *gamma, &hz)) {
                    Ok(Action::Continuous(u)) => {
                        assert!(!discrete && u.iter().all(|v| v.is_finite() && v.abs() <= 1.0), "planner action {u:?}");
                    }
                    Ok(Action::Discrete(i)) => assert!(discrete && (0..n_actions).contains(&i), "planner action {i}"),
                    Err(e) => check_error("planner_action", &e),
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), max_shrink_iters: 2000, ..ProptestConfig::default() })]

    #[test]
    fn fuzz_scenarios_and_steps(over in overrides(), seed in any::<u64>(), inputs in prop::collection::vec(input(), 0..8)) {
        run_case(&over, seed, &inputs);
    }

    #[test]
    fn fuzz_overrides_alone_never_panic(over in prop::collection::vec((key(), any_value()), 0..10)) {
        // Scenario construction only, on the full-size presets (no simulation).
        for p in commaware_core::sim::PRESETS {
            if let Err(e) = Scenario::preset(p).and_then(|s| s.with_overrides(over.clone())) {
                check_error("with_overrides", &e);
            }
        }
    }
}

// ---- Found cases, pinned (each was a failure of `fuzz_scenarios_and_steps`) ----

/// `eta = 1e300`: g(r) = eta (r - r_s)^2 + eps overflowed to inf, and the first step failed
/// with "invalid meas_cov" (Lambda infinite). Now refused by `SensingModel::validated`.
#[test]
fn found_huge_eta_overflows_lambda() {
    let e = Scenario::preset("paper_tracking").unwrap().with_overrides([("eta", Value::Float(1e300))]).unwrap_err();
    assert!(e.to_string().starts_with("invalid eta: must be in (0, 1e6]"), "{e}");
    run_case(&[("eta".into(), Value::Float(1e300))], 0, &[Input::Continuous(0.0, 0.0)]);
}

/// `n_pl = 1e300`: the path loss overflowed, the truth SNR was -inf, and `anmse_realized` was
/// NaN at reset. Now `n_pl` is bounded by `channel::MAX_N_PL` (and every dB value by
/// `channel::MAX_ABS_DB`).
#[test]
fn found_huge_path_loss_exponent_gives_nan_anmse() {
    let over = [("n_pl".to_owned(), Value::Float(1e300))];
    let e = Scenario::preset("paper_tracking").unwrap().with_overrides(over.clone()).unwrap_err();
    assert!(e.to_string().starts_with("invalid n_pl:"), "{e}");
    run_case(&over, 6_988_421_487_920_515_179, &[Input::Continuous(1.7, 0.6)]);
}

/// `beta = 1e12` m on 0.5 m cells: two measurements one cell apart were correlated to
/// 1 - 5e-13, and a plain step failed mid-episode ("duplicate position ... singular"). Now
/// beta is bounded by `sim::scenario::MAX_BETA_CELLS` truth cells at construction.
#[test]
fn found_huge_beta_makes_a_step_fail_mid_episode() {
    let over = [("beta".to_owned(), Value::Float(1e12))];
    let e = Scenario::preset("paper_tracking").unwrap().with_overrides(over.clone()).unwrap_err();
    assert!(e.to_string().starts_with("invalid beta: must be <="), "{e}");
    let inputs = [Input::Discrete(24), Input::Continuous(-1.44, 0.78), Input::Continuous(1.0, 0.0)];
    run_case(&over, 12_174_329_617_341_377_116, &inputs);
}

/// Obstacles covering the whole workspace were blamed on `prior_fraction` ("need 3 <= n <= 0
/// (free cells)"); now the error names `obstacles` (found by tests/test_properties.py).
#[test]
fn found_obstacles_covering_everything_blame_the_obstacles() {
    let over = [("obstacles".to_owned(), Value::List(vec![floats(&[-100.0, -100.0, 100.0, 100.0])]))];
    let e = Scenario::preset("paper_tracking").unwrap().with_overrides(over.clone()).unwrap_err();
    assert!(e.to_string().starts_with("invalid obstacles: leave 0 free truth cells"), "{e}");
    run_case(&over, 0, &[]);
}

/// `target_a = [1e300, 1e300, 0, 0]`: the squares in ||A||_2 overflowed, the norm came out NaN,
/// `max(NaN, 1)` = 1 let the growth check pass, and Lambda was infinite at the first step.
/// Now the norm is computed on A scaled to max |a_ij| = 1 (and a non-finite norm is refused).
#[test]
fn found_huge_target_a_passed_the_growth_check() {
    let over = [("target_a".to_owned(), floats(&[1e300, 1e300, 0.0, 0.0]))];
    let e = Scenario::preset("paper_tracking").unwrap().with_overrides(over.clone()).unwrap_err();
    assert!(e.to_string().starts_with("invalid target_a: the target could reach"), "{e}");
    run_case(&over, 10_731_257_584_680_342_041, &[Input::Continuous(1.85, -0.64), Input::Discrete(5)]);
}

/// `target_a = [88.5, -1, -1, 0]` over 12 steps: the range stayed far below the limit, but the
/// filter's P (eigenvalues ~88.5^2t and ~Theta) lost numerical definiteness and a plain step
/// failed mid-episode ("the estimate diverged"). Now the worst-case condition number of P is
/// bounded at construction (`sim::scenario::MAX_FILTER_COND`).
#[test]
fn found_ill_conditioned_filter_failed_mid_episode() {
    let over = [("target_a".to_owned(), floats(&[88.503_942_657_482_31, -1.0, -1.0, 0.0]))];
    let mut all = base();
    all.extend(over.iter().cloned());
    let e = Scenario::preset("paper_tracking").unwrap().with_overrides(all).unwrap_err();
    assert!(e.to_string().starts_with("invalid target_a: the filter's covariance"), "{e}");
    run_case(&over, 14_198_056_222_752_407_584, &[Input::Continuous(1.4, 1.03), Input::Continuous(1.08, -1.0)]);
}
