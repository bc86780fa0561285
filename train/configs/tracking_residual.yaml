# Residual PPO over the non-myopic planner (H=12, B=16), default TargetTracking-v0 (paper_tracking).
# The agent sees the planner's action ("planner" entry) and adds 0.5 x its own output; the action head starts
# at zero, so the agent starts as the planner. Reward -tr P(t+1|t+1): the return is -T x the evaluation metric.
commaware/TargetTracking-v0:
  n_envs: 8
  n_timesteps: 409600
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0, zero_init_action=True, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_tracking
    reward_mode: neg_trace_p
  env_wrapper:
    - train.wrappers.PlannerResidual:
        objective: tgt
        horizon: 12
        beam_width: 16
        scale: 0.5
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 1.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  target_kl: 0.02
train:
  seed: 0
  torch_threads: 1
  env_threads: 1
  planner_threads: 2
  checkpoint_freq: 51200
  eval_freq: 102400
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tgt, nonmyopic]
# python -m train.sweep --config train/configs/tracking_residual.yaml --seeds 5 --search grid (train/README.md)
sweep:
  learning_rate: {choice: [3.0e-5, 1.0e-4, 3.0e-4]}
  gamma: {choice: [0.95, 0.98]}
