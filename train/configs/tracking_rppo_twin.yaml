# RecurrentPPO (sb3-contrib, LSTM policy) as a residual over the non-myopic planner (H=12, B=16) with planner
# twins, default TargetTracking-v0 (paper_tracking): tracking_twin.yaml with an LSTM (64 units, actor and
# critic) between MapCNN and the heads, so the agent can carry memory across steps (the observation is the
# current belief only). The action head starts at zero: the untrained agent is the planner.
commaware/TargetTracking-v0:
  n_envs: 8
  n_timesteps: 102400
  policy: train.policies.MapLstmPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64], vf=[64]), lstm_hidden_size=64, log_std_init=-1.0, zero_init_action=True, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128))"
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
  algo: recurrentppo
  seed: 0
  torch_threads: 1
  env_threads: 1
  planner_threads: 2
  planner_twin: true
  checkpoint_freq: 20480
  eval_freq: 51200
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tgt, nonmyopic]
