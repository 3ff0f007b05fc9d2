# The end-to-end experiment (console script `experiment`, the README's main job). Every value
# is checked by belt_experiment/config.py. Seconds are sim time unless noted.
output_dir: out/experiment
seeds:                     # truth seeds; held_out are for the results table only (never tune on
                           # them); a second range is a run's option (--held-out-seed)
  identification: -1       # truth seed of the belt the pull test identifies (-1: the
                           # cell's belt as made; each instance's is within its tolerance)
  demonstrations: 1        # demonstration i runs on truth seed demonstrations + i
  held_out: 1001           # held-out instance i on truth seed held_out + i
  offline_paths: 0         # the planner batch's randomisation
  training: 0              # policy training and the pairing of virtual demonstrations
sizes:
  full:                    # the default run (the paper's sizes)
    offline_paths: 100
    demonstrations: 10     # offline paths 0..9, corrected by the simulated operator
    virtual_demonstrations: 100
    held_out: 10           # randomised task instances every condition is evaluated on
    max_epochs: 200
  quick:                   # what CI runs end to end
    offline_paths: 10
    demonstrations: 2
    virtual_demonstrations: 20
    held_out: 1
    max_epochs: 20
training:
  demonstrations: successful   # the policies learn from the demonstrations that seated the
                               # belt (`all`: from every one); with fewer than 2 successes, all
  pulley: measured             # states relative to the target pulley each demonstration measured,
                               # and each held-out instance's measured pulley as the goal of its
                               # served path (`nominal`: the modelled pulley for all, as the planner)
episode:
  settle_before_release: 1.0   # s after the reference ends, still holding the belt
  settle_after_release: 1.0    # s after letting go, before the sim evaluates the belt
  wall_timeout: 180.0          # s of wall time an episode may take before it is a failure
  service_timeout: 60.0        # s of wall time a service call may take (the batch: 20x)
# The cell's node graph runs with belt_bringup's config/cell.yaml; a file named here (relative
# to this one) replaces it.
cell_parameters: ''
