# Expert iteration of the beam search's learned leaf value on paper_tracking (python -m train.exit; train/exit.py).
# Sized from a timed run: 8 episodes of H 12 / B 16 take ~3 s on one loaded core (vector env, one thread), so an
# iteration (64 rollouts + 4 lambdas x 100 validation episodes) is ~3-4 min and the run ~25 min.
exit:
  scenario: paper_tracking
  env_id: commaware/TargetTracking-v0
  objective: tgt
  horizon: 12
  beam_width: 16
  iterations: 6
  episodes_per_iteration: 64
  validation_episodes: 100
  n_envs: 8
  hidden: [32, 32]
  epochs: 300
  lr: 3.0e-3
  weight_decay: 1.0e-4
  holdout: 0.2
  # V = -lambda * y_hat: measured spreads over a decision's 16 final paths, objective 0.3-0.9 and y_hat 0.1-0.4 m^2
  lambdas: [0.1, 0.3, 1.0, 3.0]
  seed: 0
