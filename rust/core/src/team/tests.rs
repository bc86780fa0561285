use super::*;
use crate::planning::{HorizonConfig, candidate_controls};
use crate::sim::{ActionType, Scenario, Value};
use rand::{Rng, SeedableRng};

/// A small scenario (as `sim::tests`): 20 m x 20 m at 0.5 m, 8 x 8 belief map, T = -40 dB so
/// that the link is lost ~8 m from q_b (many dropped packets, backlogs that build and drain).
pub(super) fn small(task: &str, extra: &[(&str, Value)]) -> Scenario {
    let f = |v: &[f64]| Value::List(v.iter().map(|x| Value::Float(*x)).collect());
    let mut kv: Vec<(&str, Value)> = vec![
        ("task", Value::Str(task.into())),
        ("x", f(&[0.0, 20.0])),
        ("y", f(&[0.0, 20.0])),
        ("base_station", f(&[14.1, 14.1])),
        ("map_shape", Value::Int(8)),
        ("prior_fraction", Value::Float(0.02)),
        ("target_x0", f(&[5.0, 5.0])),
        ("threshold_db", Value::Float(-40.0)),
        ("max_episode_steps", Value::Int(60)),
    ];
    kv.extend(extra.iter().cloned());
    Scenario::preset("paper_tracking").unwrap().with_overrides(kv).unwrap()
}

fn team_of(s: Scenario, n: usize) -> Team {
    Team::new(TeamScenario { scenario: s, n_robots: n, robot_starts: None }).unwrap()
}

fn random_action(s: &Scenario, rng: &mut impl Rng) -> Action {
    match s.action_type {
        ActionType::Continuous => Action::Continuous([rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5)]),
        ActionType::Discrete => Action::Discrete(rng.random_range(0..s.n_discrete_actions() as i64)),
    }
}

#[test]
fn autotraits() {
    fn has<T: Send + Sync>() {}
    has::<Team>();
}

#[test]
fn one_robot_is_the_single_robot_sim_bit_for_bit() {
    let (mut dropped, mut drained) = (0, 0);
    for task in ["target_tracking", "comm_aware", "channel_learning"] {
        for extra in [vec![], vec![("action_type", Value::Str("discrete".into()))]] {
            let s = small(task, &extra);
            for seed in [3, 11] {
                let mut sim = Sim::new(s.clone()).unwrap();
                let mut team = team_of(s.clone(), 1);
                let (o, i) = sim.reset(seed).unwrap();
                let (to, ti, tt) = team.reset(seed).unwrap();
                assert_eq!((&to[0].obs, &ti[0]), (&o, &i));
                assert!(to[0].others.is_empty());
                assert_eq!(tt.trace_p, i.trace_p);
                let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
                for t in 0..60 {
                    // Random moves, and every third step the planners (greedy and horizon).
                    let a = if t % 3 == 2 {
                        let (obj, hz) = if t % 2 == 0 {
                            ("chnl", HorizonConfig::GREEDY)
                        } else {
                            ("tgt", HorizonConfig { horizon: 3, beam_width: 4 })
                        };
                        let a = sim.planner_action_horizon(obj, None, &hz).unwrap();
                        let b = team.planner_actions(TeamPlanner::Independent, obj, None, &hz).unwrap();
                        let c = team.planner_actions(TeamPlanner::Sequential, obj, None, &HorizonConfig::GREEDY);
                        assert_eq!(vec![a], b, "{task} t={t}");
                        if hz.horizon == 1 {
                            assert_eq!(vec![a], c.unwrap(), "one robot has no one to condition on");
                        }
                        a
                    } else {
                        random_action(&s, &mut rng)
                    };
                    let st = sim.step(a).unwrap();
                    let backlog_before = team.backlog_len(0).unwrap();
                    let ts = team.step(&[a]).unwrap();
                    assert_eq!(ts.obs[0].obs, st.obs, "{task} seed {seed} t={t}");
                    assert_eq!(ts.infos[0], st.info, "{task} seed {seed} t={t}");
                    assert_eq!(ts.terms[0], st.reward);
                    assert_eq!(team.positions().unwrap(), vec![*sim.trajectory().unwrap().last().unwrap()]);
                    assert_eq!(team.target().unwrap(), sim.target().unwrap());
                    assert_eq!(ts.team.trace_p, st.info.trace_p);
                    // The robot's belief is the sim's predictor; the station holds all but the backlog.
                    let (p, q) = (team.belief(0).unwrap(), sim.predictor().unwrap());
                    assert_eq!(p.measurements(), q.measurements());
                    assert_eq!(p.belief_maps().unwrap(), q.belief_maps().unwrap());
                    let backlog = team.backlog_len(0).unwrap();
                    assert_eq!(team.station().unwrap().n_measurements() + backlog, q.n_measurements());
                    if task != "channel_learning" || (backlog == 0 && backlog_before == 0) {
                        assert_eq!(ts.reward, st.reward, "{task} t={t}");
                    }
                    dropped += usize::from(!st.info.received);
                    drained += usize::from(backlog_before > 0 && backlog == 0);
                }
            }
        }
    }
    // The test saw dropped packets and backlogs delivered late.
    assert!(dropped > 50 && drained > 5, "dropped {dropped}, drained {drained}");
}

#[test]
fn the_station_holds_the_delivered_measurements_and_each_robot_its_backlog_too() {
    for task in ["target_tracking", "channel_learning"] {
        let s = small(task, &[]);
        let mut team = team_of(s.clone(), 3);
        team.reset(5).unwrap();
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(5);
        let mut private_seen = 0;
        for _ in 0..60 {
            let a: Vec<Action> = (0..3).map(|_| random_action(&s, &mut rng)).collect();
            let st = team.step(&a).unwrap();
            let station = team.station().unwrap();
            let key = |p: &Point| (p[0].to_bits(), p[1].to_bits());
            let mut station_set: Vec<_> = station.measurements().0.iter().map(key).collect();
            station_set.sort_unstable();
            let unique = station_set.windows(2).all(|w| w[0] != w[1]);
            assert!(unique, "a cell added twice");
            for i in 0..3 {
                let b = team.belief(i).unwrap();
                let backlog = team.backlog_len(i).unwrap();
                assert_eq!(b.n_measurements(), station.n_measurements() + backlog);
                if backlog == 0 {
                    assert!(std::ptr::eq(b, station), "an empty backlog reads the station's predictor");
                } else {
                    private_seen += 1;
                    assert!(!st.infos[i].received);
                    let mut set: Vec<_> = b.measurements().0.iter().map(key).collect();
                    set.sort_unstable();
                    assert!(station_set.iter().all(|m| set.binary_search(m).is_ok()));
                    // Its belief equals a predictor fit on the same set (order differs: rounding).
                    let (mean, var) = b.belief_maps().unwrap();
                    let mut fresh = ChannelPredictor::new(*b.config()).unwrap();
                    fresh.set_belief_grid(b.belief_grid().to_vec()).unwrap();
                    fresh.fit(b.measurements().0, b.measurements().1).unwrap();
                    let (m2, v2) = fresh.belief_maps().unwrap();
                    for (x, y) in mean.iter().zip(&m2).chain(var.iter().zip(&v2)) {
                        assert!((x - y).abs() <= 1e-7 * (1.0 + y.abs()), "{x} vs {y}");
                    }
                }
            }
            assert_eq!(st.team.n_received, st.infos.iter().filter(|i| i.received).count());
            assert_eq!(st.team.n_measurements, station.n_measurements());
            assert_eq!(st.obs[1].others.len(), 4);
        }
        assert!(private_seen > 10, "{task}: {private_seen}");
    }
}

#[test]
fn always_connected_robots_share_one_belief() {
    let s = small("channel_learning", &[("threshold_db", Value::Float(-150.0))]);
    let mut team = team_of(s.clone(), 4);
    team.reset(2).unwrap();
    let k0 = team.station().unwrap().n_measurements();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(2);
    for _ in 0..10 {
        let a: Vec<Action> = (0..4).map(|_| random_action(&s, &mut rng)).collect();
        let st = team.step(&a).unwrap();
        assert_eq!(st.team.n_received, 4);
        // Every robot's observation maps are the station's.
        assert!(st.obs.windows(2).all(|w| w[0].obs.maps == w[1].obs.maps));
        assert!(st.reward > 0.0);
    }
    assert!(team.station().unwrap().n_measurements() > k0 + 20);
}

#[test]
fn same_seed_same_team_rollout() {
    let s = small("comm_aware", &[]);
    let run = |seed: u64| {
        let mut team = team_of(s.clone(), 3);
        team.reset(seed).unwrap();
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(1);
        (0..30)
            .map(|t| {
                let a = if t % 2 == 0 {
                    team.planner_actions(TeamPlanner::Sequential, "trace_p", None, &HorizonConfig::GREEDY).unwrap()
                } else {
                    (0..3).map(|_| random_action(&s, &mut rng)).collect()
                };
                team.step(&a).unwrap()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(4), run(4));
    assert_ne!(run(4), run(5));
}

#[test]
fn robot_zero_draws_as_the_single_robot_and_the_others_their_own() {
    let s = small("target_tracking", &[]);
    let mut one = team_of(s.clone(), 1);
    let mut three = team_of(s, 3);
    one.reset(8).unwrap();
    three.reset(8).unwrap();
    let (p1, p3) = (one.positions().unwrap(), three.positions().unwrap());
    assert_eq!(p1[0], p3[0]);
    assert!(p3[1] != p3[0] || p3[2] != p3[0]);
}

/// The sequential `trace_p` choice of robot 1 is the best candidate of the team objective given
/// robot 0's choice, by brute force over the candidate set (no refinement).
#[test]
fn sequential_trace_p_is_the_brute_force_argmax_given_the_earlier_robot() {
    let s = small("target_tracking", &[("planner_refine", Value::Bool(false)), ("threshold_db", Value::Float(-60.0))]);
    let mut team =
        Team::new(TeamScenario { scenario: s, n_robots: 2, robot_starts: Some(vec![[8.0, 5.0], [8.0, 5.5]]) }).unwrap();
    team.reset(1).unwrap();
    let a = team.planner_actions(TeamPlanner::Sequential, "trace_p", None, &HorizonConfig::GREEDY).unwrap();
    let ind = team.planner_actions(TeamPlanner::Independent, "trace_p", None, &HorizonConfig::GREEDY).unwrap();
    assert_eq!(a[0], ind[0], "robot 0 has no one before it");
    let sim = team.sim();
    let kf = team.filter().unwrap();
    let (x, j) = (kf.predict().0, kf.predicted_information());
    let pos = team.positions().unwrap();
    let p_at = |q: Point| {
        let c = sim.truth_ws.cell_center(sim.truth_cell(q));
        let (m, v) = team.belief(1).unwrap().predict(c).unwrap();
        probability_above(m, v, sim.scenario.threshold_db)
    };
    let u0 = sim.control(a[0]).unwrap();
    let q0 = [pos[0][0] + u0[0], pos[0][1] + u0[1]];
    let value = |q: Point| {
        let mut m = j;
        for (qq, p) in [(q0, p_at(q0)), (q, p_at(q))] {
            let li = sim.sensing.noise_info(qq, x);
            for r in 0..2 {
                for c in 0..2 {
                    m[r][c] += p * li[r][c];
                }
            }
        }
        // tr(M^-1) by the explicit inverse.
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        -(m[1][1] / det + m[0][0] / det)
    };
    let best = candidate_controls(&sim.planner)
        .into_iter()
        .map(|u| [pos[1][0] + u[0], pos[1][1] + u[1]])
        .filter(|q| sim.truth_ws.is_free(*q))
        .map(value)
        .fold(f64::NEG_INFINITY, f64::max);
    let u1 = sim.control(a[1]).unwrap();
    let got = value([pos[1][0] + u1[0], pos[1][1] + u1[1]]);
    assert!((got - best).abs() <= 1e-9 * best.abs(), "{got} vs {best}");
    // Knowing robot 0's choice moves robot 1 (it is not the independent choice here).
    assert_ne!(a[1], ind[1]);
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let s = small("target_tracking", &[]);
    let mut team = team_of(s.clone(), 2);
    let a = Action::Continuous([0.1, 0.0]);
    assert!(matches!(team.step(&[a, a]), Err(CoreError::InvalidState(_))));
    team.reset(0).unwrap();
    let e = team.step(&[a]).unwrap_err();
    assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "actions"), "{e}");
    let e = team.step(&[a, Action::Discrete(1)]).unwrap_err();
    assert!(e.to_string().contains("action"), "{e}");
    let e = team.step(&[a, Action::Continuous([f64::NAN, 0.0])]).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    assert!(team.belief(2).unwrap_err().to_string().contains("robot"));
    let hz = HorizonConfig::GREEDY;
    let e = team.planner_actions(TeamPlanner::Independent, "best", None, &hz).unwrap_err();
    assert!(e.to_string().contains("objective"), "{e}");
    let e = team
        .planner_actions(TeamPlanner::Sequential, "chnl", None, &HorizonConfig { horizon: 3, beam_width: 2 })
        .unwrap_err();
    assert!(e.to_string().contains("horizon"), "{e}");
    assert!(TeamPlanner::from_name("joint").unwrap_err().to_string().contains("team"));
    let mut learn = team_of(small("channel_learning", &[]), 2);
    learn.reset(0).unwrap();
    assert!(learn.planner_actions(TeamPlanner::Sequential, "trace_p", None, &hz).is_err());
    assert!(learn.planner_actions(TeamPlanner::Sequential, "chnl_optimal", None, &hz).is_err());
    let bad = TeamScenario { scenario: s, n_robots: 0, robot_starts: None };
    assert!(Team::new(bad).unwrap_err().to_string().contains("n_robots"));
    // The step after an error is refused until a reset (the partly stepped episode is dropped)
    // only for errors inside the step; bad actions leave the episode as it was.
    assert!(team.step(&[a, a]).is_ok());
}

#[test]
fn render_state_is_the_stations_and_one_robot_is_sims() {
    let s = small("target_tracking", &[]);
    let mut team = team_of(s.clone(), 1);
    let mut sim = Sim::new(s.clone()).unwrap();
    assert!(team.render_state().is_err());
    team.reset(5).unwrap();
    sim.reset(5).unwrap();
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..20 {
        let a = random_action(&s, &mut rng);
        team.step(&[a]).unwrap();
        sim.step(a).unwrap();
    }
    let (r, q) = (team.render_state().unwrap(), sim.render_state().unwrap());
    assert_eq!(
        (&r.truth_snr_db, &r.mean_db, &r.std_db, &r.p_connect),
        (&q.truth_snr_db, &q.mean_db, &q.std_db, &q.p_connect)
    );
    assert_eq!((&r.trajectory, r.target, r.target_cov, r.t), (&q.trajectory, q.target, q.target_cov, q.t));
    // Three robots: the station's measurements (what it received), robot 0's path.
    let mut team = team_of(s.clone(), 3);
    team.reset(5).unwrap();
    for _ in 0..20 {
        let a: Vec<Action> = (0..3).map(|_| random_action(&s, &mut rng)).collect();
        team.step(&a).unwrap();
    }
    let r = team.render_state().unwrap();
    assert_eq!(r.measurements.len(), team.station().unwrap().n_measurements());
    assert_eq!(r.trajectory, team.trajectory(0).unwrap());
    assert_eq!((r.t, r.trajectory.len()), (20, 21));
}

/// The backlog as a block over the station's factor (`Private::Block`) against the private copy
/// of the station's predictor it replaces: on random episodes with dead zones (T = -40 dB, about
/// half the packets dropped), every output agrees to ~1e-9 (the f32 maps to their rounding), and
/// the robots' beliefs as predictors (what the planners read) are the copies bit for bit (asked
/// for every step from t = 20 on, before that never).
#[test]
fn backlog_blocks_give_the_private_copies_predictions() {
    let close = |a: f64, b: f64, what: &str| {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-3) || (a.is_nan() && b.is_nan()), "{what}: {a} vs {b}");
    };
    let (mut with_backlog, mut worst) = (0, 0.0f64);
    for task in ["target_tracking", "channel_learning"] {
        let s = small(task, &[]);
        for seed in [1, 5] {
            let mut block = team_of(s.clone(), 3);
            let mut copy = team_of(s.clone(), 3);
            assert!(!block.private_copies);
            copy.private_copies = true;
            let (ob, ib, _) = block.reset(seed).unwrap();
            let (oc, ic, _) = copy.reset(seed).unwrap();
            assert_eq!((ob, ib), (oc, ic));
            let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
            for t in 0..60 {
                let a: Vec<Action> = (0..3).map(|_| random_action(&s, &mut rng)).collect();
                let (sb, sc) = (block.step(&a).unwrap(), copy.step(&a).unwrap());
                close(sb.reward, sc.reward, "reward");
                for i in 0..3 {
                    let what = format!("{task} seed {seed} t={t} robot {i}");
                    close(sb.terms[i], sc.terms[i], &what);
                    let (x, y) = (&sb.infos[i], &sc.infos[i]);
                    assert_eq!((x.received, x.n_measurements, x.trace_p), (y.received, y.n_measurements, y.trace_p));
                    for (u, v) in [(x.p_connect, y.p_connect), (x.anmse, y.anmse), (x.prediction_mse, y.prediction_mse)]
                    {
                        close(u, v, &what);
                    }
                    let (mb, mc) = (&sb.obs[i].obs.maps, &sc.obs[i].obs.maps);
                    for (u, v) in mb.iter().zip(mc) {
                        assert!((u - v).abs() <= 1e-5 * v.abs().max(1.0), "{what}: maps {u} vs {v}");
                    }
                    assert_eq!(sb.obs[i].others, sc.obs[i].others);
                    assert_eq!(block.backlog_len(i).unwrap(), copy.backlog_len(i).unwrap());
                    if block.backlog_len(i).unwrap() > 0 && t >= 20 {
                        with_backlog += 1;
                        let (pb, pc) = (block.belief(i).unwrap(), copy.belief(i).unwrap());
                        assert!(pb == pc, "{what}: the planners' belief is the copy, bit for bit");
                        for q in [[3.1, 4.2], [15.0, 15.0], block.positions().unwrap()[i]] {
                            let ((m0, v0), (m1, v1)) = (pc.predict(q).unwrap(), pb.predict(q).unwrap());
                            worst = worst.max((m1 - m0).abs() / m0.abs()).max((v1 - v0).abs() / v0.abs().max(1e-3));
                        }
                    }
                }
                assert_eq!(sb.team, sc.team);
            }
        }
    }
    assert!(with_backlog > 100, "robots with a backlog: {with_backlog}");
    assert!(worst < 1e-9, "beliefs differ by {worst:e}");
}
