# SAC hyperparameters in rl-zoo3's layout: one complete entry per env id, `default` for every other id (see
# ppo.yml for the two commands that train from this file, and agents/config.py for the keys).
default:
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los}
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: {net_arch: [64, 64]}
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 5000, eval_episodes: 1}

auv_current_env/R2D4-VortexPair3-v0:
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 10.0}
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: {net_arch: [64, 64]}
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 5000, eval_episodes: 1}

auv_current_env/R2D4-RandomEddies-v0:
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 10.0, current_patch: 3, patch_spacing: 100.0}
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: {net_arch: [64, 64]}
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 5000, eval_episodes: 20}
