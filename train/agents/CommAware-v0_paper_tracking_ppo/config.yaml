# Plain PPO from scratch (no planner in the loop, no demonstrations) on CommAware-v0 (paper_tracking) with its
# default reward: the normalised J_tot of the action taken (Eq. 21, J_tgt / ((1 + 1/rho) / eps) + gamma(t) J_chnl /
# alpha, the env's reward_mode "expected"), so the return is what greedy J_tot maximises step by step; the issue's
# goal is a return above greedy J_tot's own. The CNN sees the maps cropped to 33 x 33 cells around the robot
# (MapCNN egocentric=33, as tracking_ppo.yaml: both terms of J_tot are read at the robot's next cell). Validation on
# the episode return against greedy J_tot and greedy J_tgt.
#   python -m train.ppo --config train/configs/commaware_ppo.yaml          # -> runs/train/commaware_ppo/
# Size: tracking_wall_ppo.yaml (the same network and rollouts) ran at about 300 steps/s on one core of the loaded
# 2-core machine, plus about 40 s per 100-episode validation, so 122,880 steps with 4 validations are about 10 min:
# the helper's time box (10-20 min per run), not a converged run.
commaware/CommAware-v0:
  n_envs: 8
  n_timesteps: 81920
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128, egocentric=33))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_tracking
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
  eval_freq: 28672
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tot, greedy_tgt]
  eval_metric: episode_return
