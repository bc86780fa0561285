# Residual PPO over the non-myopic planner (H=12, B=16) with planner twins, default TargetTracking-v0 (paper_tracking).
# The agent sees the planner's action ("planner" entry) and adds 0.5 x its own output; the action head starts
# at zero, so the agent starts as the planner. Reward -tr P(t+1|t+1) minus that of a twin env on the same seed that
# follows the planner (train.planner_twin): the world's luck cancels, the return is T x (planner - agent) mean tr P.
commaware/TargetTracking-v0:
  n_envs: 8
  n_timesteps: 245760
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
  gamma: 0.95
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0
  target_kl: 0.02
train:
  seed: 0
  torch_threads: 1
  env_threads: 1
  planner_threads: 2
  planner_twin: true
  checkpoint_freq: 30720
  eval_freq: 61440
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tgt, nonmyopic]
# python -m train.sweep --config train/configs/tracking_twin.yaml --seeds 5 (random search, train/README.md)
sweep:
  num_samples: 4
  learning_rate: {loguniform: [3.0e-5, 3.0e-4]}
  clip_range: {choice: [0.1, 0.2]}
