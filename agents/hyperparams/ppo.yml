# PPO hyperparameters in rl-zoo3's layout: one complete entry per env id, `default` for every other id (an entry
# is not laid over `default`). The same file trains with
#   auv-train --algo ppo --env ID [--hyperparams FILE]
#   python -m rl_zoo3.train --algo ppo --env ID -conf agents/hyperparams/ppo.yml --gym-packages auv_current_env
# Keys: see agents/config.py. "lin_<x>" is a linear decay from x to 0; policy_kwargs is the string the zoo
# evaluates (auv-train reads it without evaluating). The callback scores evaluations against the minimum-time
# reference (success, t/t*); its eval_freq (environment steps) and eval_episodes are auv-train's defaults too.
default:
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: false}
  # heading-los: action 0 is pure pursuit (PN), a strong prior the policy starts near (mean 0, small std).
  # A heading held for 10 s (the autopilot flies it at every 0.1 s physics step) keeps the horizon short.
  env_kwargs: {action_mode: heading-los, control_period: 10.0}
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.5)"
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 10000, eval_episodes: 1}

auv_current_env/R2D4-VortexPair3-v0:
  # One fixed field, so one deterministic evaluation episode says it all; a decaying step size to settle.
  # The optimum passes on the far side of source No. 1, away from PN's path: a heading held 30 s makes each
  # exploratory deviation last long enough to find it (with 10 s, PPO stayed on PN's side at t/t* ~1.14).
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 30.0}
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.5)"
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 10000, eval_episodes: 1}

auv_current_env/R2D4-RandomEddies-v0:
  # A new field every episode: the agent sees it through a 5 x 5 patch of current samples 100 m apart
  # (400 m across, about two eddy core radii); evaluated on 50 held-out fields (seeds 1000000..1000049).
  policy: MlpPolicy
  n_timesteps: 2000000
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 10.0, current_patch: 5, patch_spacing: 100.0}
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.5)"
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 50000, eval_episodes: 50}

auv_current_env/R2D4-OceanSampleRandom-v0:
  # The shipped ocean-model sample, a random start and goal on water every episode (running aground ends it
  # as leaving the domain does); evaluated on 50 held-out pairs (seeds 1000000..1000049). A land cell of the
  # current patch reads as still water, but the coast is the same in every episode, so the position in the
  # observation says where it is. The random-eddies entry's settings with a budget of 800 k steps (the
  # validation success reached 98 % at 400 k steps in the run that chose it).
  policy: MlpPolicy
  n_timesteps: 800000
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 10.0, current_patch: 5, patch_spacing: 100.0}
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh, log_std_init=-1.5)"
  callback:
    agents.callbacks.MinTimeEvalCallback: {eval_freq: 100000, eval_episodes: 50}
