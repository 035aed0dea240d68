# PPO with generalized state-dependent exploration (gSDE) on vortex-pair-3: one noise draw per rollout, so the
# exploration is a consistent detour rather than per-step jitter that averages out. rl-zoo3's layout (see ppo.yml).
auv_current_env/R2D4-VortexPair3-v0:
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 10.0}
  n_steps: 256
  batch_size: 256
  gamma: 0.99
  learning_rate: 3.0e-4
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 10000, eval_episodes: 1}
