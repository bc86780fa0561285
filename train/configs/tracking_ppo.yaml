# Plain PPO from scratch (no planner in the loop, no demonstrations), default TargetTracking-v0 (paper_tracking):
# the reference score of a standard algorithm (issue 19). Reward -tr P(t+1|t+1) (normalised by VecNormalize): the
# return is -T x the evaluation metric. The CNN sees the maps cropped to 33 x 33 cells around the robot (MapCNN
# egocentric=33; train/README.md "PPO from scratch": the world-frame maps, tracking_ppo_world.yaml, are not read).
#   python -m train.ppo --config train/configs/tracking_ppo.yaml          # -> runs/train/tracking_ppo/
# Size: 819,200 steps with 6 validations of 100 episodes took 24.5 min wall (18.8 CPU-min) on the 2-core machine
# (train/README.md "The config's full length": validation is best at a third of the length, then degrades; the
# committed agent is the 81,920-step run, --total-timesteps 81920, 315 s with 2 validations).
#   python -m train.ladder --config train/configs/tracking_ppo.yaml       # the learning curves of train/README
commaware/TargetTracking-v0:
  n_envs: 8
  n_timesteps: 819200
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128, egocentric=33))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_tracking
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
  checkpoint_freq: 40960
  eval_freq: 163840
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tgt]
