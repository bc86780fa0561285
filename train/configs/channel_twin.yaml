# Residual PPO over the non-myopic planner (J_chnl over H=12 steps, B=16; the best baseline on ChannelLearning-v0)
# with planner twins, ChannelLearning-v0 (paper_learning). The agent sees the planner's action ("planner" entry)
# and adds 0.5 x its own output; the action head starts at zero, so the agent starts as the planner.
# Reward "realized": the decrease of the realised mean squared prediction error / alpha, minus that of a twin env on
# the same seed that follows the planner. Its sum is the final *realised* ANMSE (info["anmse_realized"]) up to a
# constant, not the reported metric: the final ANMSE of the evaluation (info["anmse"], Sec. II-C) is variance-based,
# sum sigma^2(q) / sum Y(q)^2, whose return is the "expected" reward's (channel_ppo.yaml). The committed agent was
# trained on this reward (a finding of a later review; kept as it was trained).
commaware/ChannelLearning-v0:
  n_envs: 8
  n_timesteps: 102400
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0, zero_init_action=True, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_learning
    reward_mode: realized
  env_wrapper:
    - train.wrappers.PlannerResidual:
        objective: chnl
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
  checkpoint_freq: 10240
  eval_freq: 30720
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [chnl_optimal, nonmyopic]
