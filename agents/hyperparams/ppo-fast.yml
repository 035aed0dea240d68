# PPO for random eddies at about twice the env-steps per second of ppo.yml's entry, learning as much per
# env-step (docs/benchmarks.md, "Training throughput (issue 26)": three seeds, 600 k steps each, mean
# validation t/t* 1.120 [1.116, 1.123] against ppo.yml's 1.125 [1.114, 1.142]):
#
#   auv-train --algo ppo --env auv_current_env/R2D4-RandomEddies-v0 --hyperparams agents/hyperparams/ppo-fast.yml
#
# ppo.yml's random-eddies entry (the shipped models were trained with it, and retraining them reproduces them)
# with two speed knobs: the training integrator rk3-path (the same model within 1 mm per 10 s step;
# evaluations fly rk4) and 32 native sub-envs of 128 steps (the same 4,096-step rollout and 512-sample
# minibatches as 8 x 512). torch takes every core, as in any auv-train run.

auv_current_env/R2D4-RandomEddies-v0:
  policy: MlpPolicy
  n_timesteps: 2000000
  n_envs: 32
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 10.0, current_patch: 5, patch_spacing: 100.0,
               integrator: rk3-path}
  n_steps: 128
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
