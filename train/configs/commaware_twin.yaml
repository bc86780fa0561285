# Residual PPO over greedy J_tot (Eq. 21 with the scenario's gamma(t); the best baseline on CommAware-v0's own
# return) with planner twins, CommAware-v0 (paper_tracking). The agent sees the planner's action ("planner"
# entry) and adds 0.5 x its own output; the action head starts at zero, so the agent starts as the planner.
# Reward: the env's (the normalised J_tot of the action taken) minus that of a twin env on the same seed that
# follows the planner (train.planner_twin), so the world's luck cancels. Validation on the J_tot return.
# Tried first: lr 1e-4, log_std -1, 1024-step rollouts fell from return 152 to 67 on the validation seeds within 2
# updates; lr 3e-5, log_std -1.5, 2048-step rollouts, 5 epochs, target_kl 0.02 fell to 94 at 61k steps (stopped).
# With advantages that are mostly noise (the twin difference of a near-optimal greedy move), normalised advantages
# give every update the same size, so the mean action random-walks away from the planner. This config takes
# fewer, better-averaged steps: 4096-step rollouts, 3 epochs, target_kl 0.005.
commaware/CommAware-v0:
  n_envs: 8
  n_timesteps: 327680
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.5, zero_init_action=True, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_tracking
  env_wrapper:
    - train.wrappers.PlannerResidual:
        objective: tot
        horizon: 1
        scale: 0.5
  n_steps: 512
  batch_size: 1024
  n_epochs: 3
  learning_rate: 3.0e-5
  gamma: 0.95
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0
  target_kl: 0.005
train:
  seed: 0
  torch_threads: 1
  env_threads: 1
  planner_threads: 2
  planner_twin: true
  checkpoint_freq: 32768
  eval_freq: 65536
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tot, greedy_tgt]
  eval_metric: episode_return
