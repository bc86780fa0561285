# Plain PPO from scratch (no planner in the loop, no demonstrations) on ChannelLearning-v0 (paper_learning): the
# reference score of a standard algorithm (issue 19; goal: a final ANMSE below random and greedy J_chnl).
# Reward "expected" (the env's default): the decrease of the spatially averaged prediction variance over the free
# belief cells / alpha. The metric, the final ANMSE (info["anmse"], Sec. II-C), is sum sigma^2(q) / sum Y(q)^2
# over the same cells, so the return is affine in it (per world); "realized" (the realised squared error) would pay
# for the predictor's luck, not the robot's. The observation has no target: maps, robot, time.
# Crop: MapCNN egocentric=63 = 2 x 32 - 1, the whole 32 x 32 map is visible from every cell, with the robot at the
# centre pixel: channel learning must see where the unmeasured (high-variance) cells are anywhere in the
# workspace, which tracking_ppo.yaml's 33 x 33 crop cuts off (from a corner it shows a quarter of the map).
#   python -m train.ppo --config train/configs/channel_ppo.yaml            # -> runs/train/channel_ppo/
# pool=2 (MapCNN averages the 63 x 63 crop's 2 x 2 blocks: 32 x 32 pixels, the whole map still visible at half the
# resolution): decided on the 100 validation seeds 9000-9099 (training seed 0, everything else as the earlier
# 49,152-step run of this config, learning rate 3e-4): validation final ANMSE 4.10e-4 / 3.86e-4 / 3.79e-4 at
# 16k / 33k / 49k steps against the un-pooled network's 4.19e-4 / 4.02e-4 / 3.80e-4 (level at the end, lower
# before), for a third of the update's cost: 2.05 ms per step (100.8 s of PPO update in 49,152 steps) against 6.4
# (313.6 s) of the un-pooled run (summary.json throughput, another load of the machine); in one process the
# network's forward + backward + Adam on a minibatch of 256 took 45 ms against 135 (144 with the crop before it
# became a slice copy).
# Size: 614,400 steps (learning rate lin_3e-4) with 7 validations of 100 episodes took 1,957 s wall, 1,099 s CPU
# (summary.json cpu_s), 297 s of it in the validations, on one core of the loaded 2-core machine (309 steps/s; the
# PPO update 1.8 ms per step). Validation final ANMSE 4.39e-4 / 3.68e-4 / 3.55e-4 / 3.43e-4 / 3.39e-4 / 3.42e-4 /
# 3.43e-4 at 0 / 102k / 205k / 307k / 410k / 512k / 614k steps (random 4.22e-4, greedy J_chnl 3.45e-4 on the same
# seeds): below greedy J_chnl from 307k, best at 410k, flat after; the committed agent is best/ (409,600 steps).
# The earlier agent (49,152 steps, un-pooled, learning rate 3e-4) reached 3.80e-4 on the same seeds.
commaware/ChannelLearning-v0:
  n_envs: 8
  n_timesteps: 614400
  policy: train.policies.MapPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5, features_extractor_kwargs=dict(channels=(16, 32, 32), features_dim=128, egocentric=63, pool=2))"
  normalize: "dict(norm_obs=False, norm_reward=True)"
  env_kwargs:
    scenario: paper_learning
    reward_mode: expected
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  learning_rate: lin_3e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
train:
  seed: 0
  torch_threads: 1
  env_threads: 1
  checkpoint_freq: 51200
  eval_freq: 102400
  eval_seed0: 9000
  eval_episodes: 100
  eval_baselines: [greedy_chnl, random]
