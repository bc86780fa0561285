# Behaviour cloning of the non-myopic planner (H=12, B=16, objective tgt) as a warm start of plain PPO,
# default TargetTracking-v0 (paper_tracking). No residual: the agent's action goes to the env as is.
#   python -m train.bc --config train/configs/tracking_bc.yaml    # -> runs/bc/tracking_bc/ (the BC actor + critic)
#   python -m train.ppo --config train/configs/tracking_bc.yaml   # -> runs/train/tracking_bc/ (PPO from it)
# Reward -tr P(t+1|t+1) (normalised; the statistics come from the demonstrations): the return is -T x the metric.
commaware/TargetTracking-v0:
  n_envs: 8
  n_timesteps: 163840
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.5, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_tracking
    reward_mode: neg_trace_p
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 3.0e-5
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  target_kl: 0.02
train:
  seed: 0
  torch_threads: 1
  env_threads: 1
  init_from: runs/bc/tracking_bc/model.zip
  checkpoint_freq: 20480
  eval_freq: 40960
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tgt, nonmyopic]
