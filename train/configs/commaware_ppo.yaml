# Plain PPO from scratch (no planner in the loop, no demonstrations) on CommAware-v0 (paper_tracking) with its
# default reward: the normalised J_tot of the action taken (Eq. 21, J_tgt / ((1 + 1/rho) / eps) + gamma(t) J_chnl /
# alpha, the env's reward_mode "expected"), so the return is what greedy J_tot maximises step by step; the issue's
# goal is a return above greedy J_tot's own. The CNN sees the maps cropped to 33 x 33 cells around the robot
# (MapCNN egocentric=33, as tracking_ppo.yaml: both terms of J_tot are read at the robot's next cell). Validation on
# the episode return against greedy J_tot and greedy J_tgt.
#   python -m train.ppo --config train/configs/commaware_ppo.yaml          # -> runs/train/commaware_ppo/
# Why the return is low (train/README.md "Every preset and id"; 20 validation seeds 9000-9019, the earlier
# 81,920-step agent): 98 % of its gap to greedy J_tot is the J_tgt term (return 34.1 = J_tgt 31.8 + gamma J_chnl 2.4
# against 152.2 = 147.5 + 4.7). J_tgt / max = P(connected) eps / g(r), g(r) = eta (r - r_s)^2 + eps, is a ring
# 0.45 m wide (half its maximum at |r - r_s| = 0.45 m, r_s = 5 m; u_max = 1 m, map cells 1.56 m): after step 50
# greedy J_tot keeps the median |r - r_s| at 0.19 m (eps / g = 0.73), PPO at 1.31 m (0.23), with a delivery ratio of
# 0.95 against 0.67. No hyperparameter was changed for this (none was tested on validation seeds in the time box).
# Size: 614,400 steps (7.5 x the earlier agent's 81,920) with learning_rate lin_3.0e-4 (annealed to 0, as RL Zoo's
# schedules, since tracking_ppo.yaml's full-length run peaked at a third of its length and then degraded) and 5
# validations of 100 episodes (0, 154k, 307k, 461k, 614k: return 3.3 -> 24.6 -> 26.8 -> 38.3 -> 39.6; greedy J_tot
# 117.8, greedy J_tgt 133.2 on the same seeds) took 1702 s wall, 948 s CPU (summary.json cpu_s), 227 s of it in the
# validations, on one core of the loaded 2-core machine. best/ (the validation-best, the existing rule) is the final
# model; the earlier 81,920-step run (constant 3.0e-4) had 36.1 at its end.
commaware/CommAware-v0:
  n_envs: 8
  n_timesteps: 614400
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128, egocentric=33))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_tracking
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  learning_rate: lin_3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
train:
  seed: 0
  torch_threads: 1
  env_threads: 1
  checkpoint_freq: 51200
  eval_freq: 153600
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_tot, greedy_tgt]
  eval_metric: episode_return
