# Plain PPO from scratch (no planner in the loop, no demonstrations) on TargetTracking-v0's hard preset
# tracking_wall: the reference score of a standard algorithm (issue 19). Everything as tracking_ppo.yaml (reward
# -tr P(t+1|t+1), normalised by VecNormalize; the CNN sees the maps cropped to 33 x 33 cells around the robot,
# MapCNN egocentric=33, the fix of train/README.md "PPO from scratch"), only the scenario and the length differ.
#   python -m train.ppo --config train/configs/tracking_wall_ppo.yaml      # -> runs/train/tracking_wall_ppo/
# Size: 163,840 steps with 5 validations of 100 episodes (0, 41k, 82k, 123k, 164k) took 653 s wall, 449 s CPU
# (summary.json cpu_s), 225 s of it in the validations, on one core of the loaded 2-core machine: the helper's
# 10-20 min time box, not a converged run (validation tr P 1.96 -> 0.459 -> 0.311 -> 0.286 -> 0.296).
commaware/TargetTracking-v0:
  n_envs: 8
  n_timesteps: 163840
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128, egocentric=33))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: tracking_wall
    reward_mode: neg_trace_p
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
train:
  seed: 0
  torch_threads: 1
  env_threads: 1
  checkpoint_freq: 20480
  eval_freq: 40960
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tgt]
