# Behaviour cloning of belt paths (docs/BC_POLICY.md): data preparation, virtual
# demonstrations, the network, training and rollout. Metres, seconds, radians.
data:
  step_length: 0.002        # demonstrations resampled every 2 mm of arc length: one policy step
  still_radius: 0.0005      # samples within this of the start/end position are standing still: trimmed
  end_repeats: 5            # the final pose as its own target this many times: teaches the policy to stop
  pulley: measured          # states relative to the target pulley each demonstration recorded (where
                            # it really was); `nominal`: the task board's modelled pulley for all
virtual:
  count: 100                # virtual demonstrations (paper: 100 virtual + 10 human)
  seed: 0                   # pairing of corrections with offline paths
  max_degree: 20            # highest Chebyshev degree tried
  holdout_every: 5          # every 5th sample held out to choose the degree
  relative_tolerance: 0.05  # lowest degree within 5 % ...
  absolute_tolerance: 1.0e-6  # ... plus 1 um of the best held-out RMSE
model:
  hidden_layers: [128, 128, 128]   # SiLU MLP: state (3 or 4) -> displacement (3) + 6D orientation (6)
  state: position_and_progress     # the tool relative to the pulley and the steps taken so far
                                   # times step_length; `position`: the paper's state alone
training:
  seed: 0
  validation_fraction: 0.2  # of the human demonstrations, held out whole (at least one)
  max_epochs: 200
  batch_size: 512
  learning_rate: 0.003      # Adam, cosine decay to 1 % over max_epochs
  state_noise: 0.0005       # std of the noise added to training states; labels still point at the demo
  progress_noise: 0.0005    # m, std of the noise added to the progress of training states (a
                            # quarter step: the phase of a rollout is exact, a step apart)
  evaluate_every: 5         # epochs between validation rollouts (and one after the last epoch)
  keep: final               # the network at the end of the schedule; `best_validation`: the one
                            # with the lowest validation rollout RMSE (docs/BC_POLICY.md)
  patience: 10              # of best_validation: rollouts without improvement before stopping
  threads: 1                # torch CPU threads (the machines are shared)
rollout:
  max_steps: 400            # step bound: a rollout that has not stopped by then is refused
  stop_step_fraction: 0.3   # stop when a predicted step is shorter than this * step_length
  stop_progress_fraction: 0.9  # ... and (a policy that sees its progress) the progress has
                            # reached this fraction of the shortest demonstration's end
  smoothing_window: 9       # Savitzky-Golay window (steps) over positions and orientations
  max_tool_speed: 0.03      # m/s, peak of the minimum-jerk timing: the task's seating
                            # speed, which policy_server checks every served path against
  sample_period: 0.1        # s between poses of the published path
  joint_velocity_scale: 0.5 # slower timing if a joint would exceed this fraction of its limit
  state_margin: 0.02        # a start state further than this outside the training states is refused
