use super::*;
use crate::planning::objective_values;
use rand::{Rng, SeedableRng};

/// A small, fast scenario: 20 m x 20 m at 0.5 m (40 x 40 truth cells), 8 x 8 belief map.
fn small(task: &str, extra: &[(&str, Value)]) -> Scenario {
    let mut kv: Vec<(&str, Value)> = vec![
        ("task", Value::Str(task.into())),
        ("x", Value::List(vec![Value::Float(0.0), Value::Float(20.0)])),
        ("y", Value::List(vec![Value::Float(0.0), Value::Float(20.0)])),
        ("base_station", Value::List(vec![Value::Float(14.1), Value::Float(14.1)])),
        ("map_shape", Value::Int(8)),
        ("prior_fraction", Value::Float(0.02)),
        ("target_x0", Value::List(vec![Value::Float(5.0), Value::Float(5.0)])),
        ("threshold_db", Value::Float(-45.0)),
        ("max_episode_steps", Value::Int(6)),
    ];
    kv.extend(extra.iter().cloned());
    Scenario::preset("paper_tracking").unwrap().with_overrides(kv).unwrap()
}

fn random_action(s: &Scenario, rng: &mut impl Rng) -> Action {
    match s.action_type {
        ActionType::Continuous => Action::Continuous([rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5)]),
        ActionType::Discrete => Action::Discrete(rng.random_range(0..s.n_discrete_actions() as i64)),
    }
}

fn rollout(sim: &mut Sim, seed: u64, n: usize) -> Vec<Step> {
    sim.reset(seed).unwrap();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| sim.step(random_action(sim.scenario(), &mut rng)).unwrap()).collect()
}

#[test]
fn autotraits() {
    fn has<T: Send + Sync>() {}
    has::<Sim>();
    has::<BatchSim>();
}

#[test]
fn same_seed_same_rollout_other_seed_other_truth() {
    for task in ["channel_learning", "target_tracking", "comm_aware"] {
        let mut a = Sim::new(small(task, &[])).unwrap();
        let mut b = Sim::new(small(task, &[])).unwrap();
        assert_eq!(rollout(&mut a, 3, 10), rollout(&mut b, 3, 10));
        assert_ne!(rollout(&mut a, 3, 10), rollout(&mut b, 4, 10));
    }
}

#[test]
fn rollouts_do_not_depend_on_the_simd_variant() {
    let mut sim = Sim::new(small("comm_aware", &[])).unwrap();
    let wide = rollout(&mut sim, 5, 6);
    crate::simd::force_baseline(true);
    let base = rollout(&mut sim, 5, 6);
    crate::simd::force_baseline(false);
    assert_eq!(wide, base);
}

#[test]
fn observations_stay_in_their_bounds() {
    for extra in [vec![], vec![("action_type", Value::Str("discrete".into()))]] {
        let mut sim = Sim::new(small("comm_aware", &extra)).unwrap();
        let bounds = sim.observation_bounds();
        for seed in 0..3 {
            for st in rollout(&mut sim, seed, 30) {
                let parts: [(&str, &[f32]); 3] =
                    [("maps", &st.obs.maps), ("robot", &st.obs.robot), ("target", st.obs.target.as_ref().unwrap())];
                for ((name, values), b) in parts.iter().zip(&bounds) {
                    assert_eq!(*name, b.name);
                    assert_eq!(values.len(), b.shape.iter().product::<usize>());
                    for ((v, l), h) in values.iter().zip(&b.low).zip(&b.high) {
                        assert!(v.is_finite() && l <= v && v <= h, "{name}: {v} not in [{l}, {h}]");
                    }
                }
                assert!(st.reward.is_finite());
            }
        }
    }
}

#[test]
fn staying_or_infeasible_moves_do_not_measure_again() {
    let mut sim =
        Sim::new(small("target_tracking", &[("robot_start", Value::List(vec![Value::Float(0.3), Value::Float(0.3)]))]))
            .unwrap();
    let (_, info0) = sim.reset(1).unwrap();
    let st = sim.step(Action::Continuous([0.0, 0.0])).unwrap();
    assert!(!st.info.moved);
    let k1 = st.info.n_measurements;
    assert!(k1 <= info0.n_measurements + 1);
    // Out of the workspace: stays, same cell, no new measurement.
    let st = sim.step(Action::Continuous([-1.0, -1.0])).unwrap();
    assert!(!st.info.moved);
    assert_eq!(st.info.n_measurements, k1);
    // A real move to a new cell adds one.
    let st = sim.step(Action::Continuous([1.0, 0.0])).unwrap();
    assert!(st.info.moved);
    assert_eq!(st.info.n_measurements, k1 + 1);
}

#[test]
fn expected_rewards_are_the_planners_normalised_objectives() {
    for (task, objective) in [("target_tracking", "tgt"), ("comm_aware", "tot")] {
        let mut sim =
            Sim::new(small(task, &[("robot_start", Value::List(vec![Value::Float(8.0), Value::Float(8.0)]))])).unwrap();
        sim.reset(5).unwrap();
        for step in 0..4 {
            let ep = sim.ep.as_ref().unwrap();
            let q_next = [ep.robot[0] + 0.6, ep.robot[1] + 0.3];
            let gamma = sim.scenario.gamma_schedule().unwrap().gamma(ep.t);
            let ctx = PlanContext {
                workspace: &sim.truth_ws,
                predictor: &ep.predictor,
                robot: ep.robot,
                target_pred: Some(ep.kf.predict().0),
                sensing: &sim.sensing,
                threshold_db: sim.scenario.threshold_db,
                cells: Some(&sim.truth_ws),
                target_a: None,
            };
            let obj = Objective::from_name(objective, Some(gamma)).unwrap();
            let want = objective_values(&ctx, obj, &[q_next]).unwrap()[0].normalized;
            let st = sim.step(Action::Continuous([0.6, 0.3])).unwrap();
            approx::assert_relative_eq!(st.reward, want, max_relative = 1e-12);
            assert!(st.info.expected_innovation >= 0.0, "step {step}");
        }
    }
}

#[test]
fn channel_learning_reward_is_the_decrease_of_the_averaged_variance() {
    let mut sim = Sim::new(small("channel_learning", &[])).unwrap();
    sim.reset(2).unwrap();
    let free = sim.free_belief.clone();
    for _ in 0..5 {
        let before = sim.predictor().unwrap().averaged_variance(Some(&free));
        let alpha = sim.predictor().unwrap().alpha_db2();
        let st = sim.step(Action::Continuous([0.9, -0.4])).unwrap();
        let after = sim.predictor().unwrap().averaged_variance(Some(&free));
        approx::assert_relative_eq!(st.reward, (before - after) / alpha, max_relative = 1e-9, epsilon = 1e-14);
    }
}

#[test]
fn control_maps_the_square_radially_into_the_disk() {
    let sim = Sim::new(small("target_tracking", &[])).unwrap();
    let u = sim.control(Action::Continuous([1.0, 1.0])).unwrap();
    approx::assert_relative_eq!(u[0].hypot(u[1]), sim.scenario.u_max_m, max_relative = 1e-15);
    assert_eq!(sim.control(Action::Continuous([0.5, -0.25])).unwrap(), [0.5, -0.25]);
    assert!(sim.control(Action::Continuous([f64::NAN, 0.0])).unwrap_err().to_string().contains("action"));
    assert!(sim.control(Action::Discrete(1)).is_err());
    let d = Sim::new(small("target_tracking", &[("action_type", Value::Str("discrete".into()))])).unwrap();
    assert_eq!(d.control(Action::Discrete(0)).unwrap(), [0.0, 0.0]);
    let u = d.control(Action::Discrete(2)).unwrap(); // heading 0, full speed
    approx::assert_relative_eq!(u[0], d.scenario.u_max_m);
    assert!(d.control(Action::Discrete(17)).is_err());
    assert!(d.control(Action::Discrete(-1)).is_err());
}

#[test]
fn batch_equals_single_sims_for_any_thread_count() {
    let scenario = small("comm_aware", &[]);
    let seeds: Vec<u64> = (10..14).collect();
    let next: Vec<Vec<u64>> = (0..20).map(|t| (0..4).map(|i| 1000 + 10 * t + i).collect()).collect();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(9);
    let actions: Vec<Vec<Action>> =
        (0..20).map(|_| (0..4).map(|_| random_action(&scenario, &mut rng)).collect()).collect();
    let run = |threads| {
        let mut b = BatchSim::new(scenario.clone(), 4, Some(threads)).unwrap();
        let first = b.reset(&seeds).unwrap();
        let steps: Vec<Vec<BatchStep>> = (0..20).map(|t| b.step(&actions[t], &next[t]).unwrap()).collect();
        (first, steps)
    };
    let (first1, steps1) = run(1);
    assert_eq!(run(2), (first1.clone(), steps1.clone()));
    // Sub-env i equals a single Sim: reset(seed_i), step, and at the horizon reset(next seed).
    for i in 0..4 {
        let mut sim = Sim::new(scenario.clone()).unwrap();
        assert_eq!(sim.reset(seeds[i]).unwrap(), first1[i]);
        for t in 0..20 {
            let mut st = sim.step(actions[t][i]).unwrap();
            let b = &steps1[t][i];
            if sim.t() == scenario.max_episode_steps {
                assert_eq!(b.last, Some((st.obs.clone(), st.info)));
                let (obs, info) = sim.reset(next[t][i]).unwrap();
                (st.obs, st.info, st.truncated) = (obs, info, true);
            } else {
                assert_eq!(b.last, None);
            }
            assert_eq!(b.step, st);
        }
    }
}

#[test]
fn batch_rejects_bad_actions_without_stepping() {
    let mut b = BatchSim::new(small("target_tracking", &[]), 2, Some(1)).unwrap();
    assert!(b.step(&[Action::Continuous([0.0, 0.0]); 2], &[0, 0]).is_err()); // before reset
    b.reset(&[1, 2]).unwrap();
    let e = b.step(&[Action::Continuous([0.0, 0.0]), Action::Continuous([f64::NAN, 0.0])], &[0, 0]).unwrap_err();
    assert!(e.to_string().contains("actions[1]"));
    assert_eq!(b.sim(0).unwrap().t(), 0);
    assert!(b.step(&[Action::Continuous([0.0, 0.0])], &[0, 0]).unwrap_err().to_string().contains("actions"));
}

#[test]
fn planner_actions_are_in_the_action_space_and_ignore_the_truth() {
    // Two user truths equal on the prior cells and different elsewhere give the same belief,
    // hence the same planner decisions.
    let s = small("comm_aware", &[]);
    let ws = s.truth_workspace().unwrap();
    let base: Vec<f64> =
        ws.grid_points().iter().map(|p| -20.0 - 30.0 * dist(*p, s.base_station).max(0.5).log10()).collect();
    let with_truth = |v: Vec<f64>| {
        let mut s = s.clone();
        s.truth = Some(TruthMap { ny: ws.ny(), nx: ws.nx(), snr_db: v });
        Sim::new(s).unwrap()
    };
    let mut a = with_truth(base.clone());
    a.reset(7).unwrap();
    let measured = a.ep.as_ref().unwrap().measured_truth.clone();
    let other: Vec<f64> = base.iter().zip(&measured).map(|(y, m)| if *m { *y } else { y + 9.0 }).collect();
    let mut b = with_truth(other);
    b.reset(7).unwrap();
    for obj in Objective::NAMES {
        let pa = a.planner_action(obj, None).unwrap();
        assert_eq!(pa, b.planner_action(obj, None).unwrap(), "{obj}");
        let Action::Continuous(u) = pa else { panic!("continuous env") };
        assert!(u.iter().all(|v| (-1.0..=1.0).contains(v)));
    }
    assert!(a.planner_action("best", None).unwrap_err().to_string().contains("objective"));
    let mut d = Sim::new(small("target_tracking", &[("action_type", Value::Str("discrete".into()))])).unwrap();
    d.reset(1).unwrap();
    let Action::Discrete(i) = d.planner_action("tgt", None).unwrap() else { panic!("discrete env") };
    assert!((0..d.scenario.n_discrete_actions() as i64).contains(&i));
}

#[test]
fn user_truth_is_used_verbatim() {
    let s = small("target_tracking", &[]);
    let ws = s.truth_workspace().unwrap();
    let v: Vec<f64> = (0..ws.n_cells()).map(|i| -40.0 - (i % 7) as f64).collect();
    let mut s2 = s.clone();
    s2.truth = Some(TruthMap { ny: ws.ny(), nx: ws.nx(), snr_db: v.clone() });
    let mut sim = Sim::new(s2).unwrap();
    sim.reset(0).unwrap();
    assert_eq!(sim.render_state().unwrap().truth_snr_db, v);
    let (pts, ys) = sim.predictor().unwrap().measurements();
    for (p, y) in pts.iter().zip(ys) {
        assert_eq!(*y, v[ws.cell_of(*p).unwrap()]);
    }
}

#[test]
fn step_before_reset_is_an_error() {
    let mut sim = Sim::new(small("channel_learning", &[])).unwrap();
    assert!(matches!(sim.step(Action::Continuous([0.0, 0.0])), Err(CoreError::InvalidState(_))));
    assert!(sim.planner_action("chnl", None).is_err());
}

#[test]
fn the_clairvoyance_is_the_episodes_truth_and_leaves_the_episode_unchanged() {
    // x(t+1..t+H) are the positions the next steps take; `connected` decides `received`; the
    // episode of a sim that asks for clairvoyant actions (and acts otherwise) is the same bit for
    // bit as one that never asks.
    let s = small("target_tracking", &[("max_episode_steps", Value::Int(40))]);
    let (mut a, mut b) = (Sim::new(s.clone()).unwrap(), Sim::new(s.clone()).unwrap());
    a.reset(11).unwrap();
    b.reset(11).unwrap();
    let hz = HorizonConfig { horizon: 6, beam_width: 8 };
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
    let mut pending: Vec<Vec<Point>> = Vec::new();
    let ws = s.truth_workspace().unwrap();
    for t in 0..30 {
        let (connected, targets) = a.clairvoyance(hz.horizon).unwrap();
        assert_eq!(connected.len(), ws.n_cells());
        let snr = a.ep.as_ref().unwrap().truth.snr_db().to_vec();
        assert!(connected.iter().zip(&snr).all(|(c, y)| *c == (*y >= s.threshold_db)));
        assert!(a.clairvoyant_action("tgt", None, &hz, true, true).is_ok());
        pending.push(targets);
        let act = random_action(&s, &mut rng);
        let (sa, sb) = (a.step(act).unwrap(), b.step(act).unwrap());
        assert_eq!(sa, sb);
        let x = a.target().unwrap();
        assert_eq!(x, b.target().unwrap());
        for (k, path) in pending.iter().enumerate() {
            if let Some(want) = path.get(t - k) {
                assert_eq!(x, *want, "step {t}, predicted at {k}");
            }
        }
        let q = a.trajectory().unwrap()[t + 1];
        assert_eq!(sa.info.received, connected[ws.cell_of(q).unwrap()]);
    }
}

#[test]
fn the_clairvoyant_channel_planner_is_the_planner() {
    // J_chnl's kriging variances do not depend on the values: the truth adds nothing.
    let mut sim = Sim::new(small("channel_learning", &[("max_episode_steps", Value::Int(12))])).unwrap();
    sim.reset(4).unwrap();
    let hz = HorizonConfig { horizon: 4, beam_width: 8 };
    for _ in 0..10 {
        let a = sim.planner_action_horizon("chnl", None, &hz).unwrap();
        for (channel, target) in [(true, true), (true, false), (false, true)] {
            assert_eq!(sim.clairvoyant_action("chnl", None, &hz, channel, target).unwrap(), a);
        }
        sim.step(a).unwrap();
    }
    let e = sim.clairvoyant_action("tgt", None, &HorizonConfig { horizon: 0, beam_width: 8 }, true, true).unwrap_err();
    assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "horizon"), "{e}");
}
