# PPO hyperparameters, keyed by env id (rl-baselines3-zoo layout); an env id's entry is laid over `default`.
# Keys: see agents/config.py. Strings are never evaluated: "lin_<x>" is a linear decay from x to 0.
default:
  policy: MlpPolicy
  n_timesteps: 200000
  n_envs: 2
  normalize: {norm_obs: true, norm_reward: false}
  # heading-los: action 0 is pure pursuit (PN), a strong prior the policy starts near.
  env_kwargs: {action_mode: heading-los}
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: -1.5}
  eval_freq: 10000
  eval_episodes: 1
  checkpoint_freq: 10000

auv_current_env/R2D4-VortexPair3-v0:
  # One fixed field: a coarse control period keeps the horizon short (heading held 10 s, autopilot inside).
  env_kwargs: {action_mode: heading-los, control_period: 10.0}
  n_steps: 256
  batch_size: 64
  gamma: 0.99

auv_current_env/R2D4-RandomEddies-v0:
  env_kwargs: {action_mode: heading-los, control_period: 10.0, current_patch: 3, patch_spacing: 100.0}
  n_steps: 256
  batch_size: 64
  gamma: 0.99
  eval_episodes: 20
