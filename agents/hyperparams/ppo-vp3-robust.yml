# PPO on vortex-pair-3 with a jittered start (10 m, 0.1 rad), for a policy that does not depend on one exact
# trajectory; evaluated on 10 fixed jittered starts. rl-zoo3's layout (see ppo.yml).
auv_current_env/R2D4-VortexPair3-v0:
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 30.0, start_position_noise: 10.0,
               start_heading_noise: 0.1}
  n_steps: 256
  batch_size: 256
  gamma: 0.99
  learning_rate: lin_3.0e-4
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.5)"
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 10000, eval_episodes: 10}
