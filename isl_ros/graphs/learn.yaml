# The learning graph: arm + learner + babbler.
#   ros2 launch isl_ros learn.yaml robot:=3r
#   launch_graph learn.yaml robot:=3r --in-process
# Format: msgs_doc/cli.md ("Graph files").
description: online learning of the inverse statics model of the simulated arm
arguments:
  robot:
    default: 2r
    description: robot model (a URDF in sim/urdf), passed to every node
  real_time_factor:
    default: 1.0
    description: simulation speed relative to wall time (0.0 = as fast as possible)
  seed:
    default: 0
    description: random seed of the babbler
  learner:
    default: llm
    description: regressor of the learner node (llm or trig)
  max_samples:
    default: 0
    description: samples the babbler sends before it stops (0 = never)
nodes:
  - executable: arm
    name: arm
    required: true
    parameters:
      robot: $(arg robot)
      real_time_factor: $(arg real_time_factor)
  - executable: learner
    name: learner
    parameters:
      robot: $(arg robot)
      learner: $(arg learner)
  # Direction Sampling needs no predefined goals; for Goal Babbling on the
  # paper's Table 1 targets use `ros2 run isl_ros learn` (it computes the goals).
  - executable: babbler
    name: babbler
    parameters:
      mode: direction_sampling
      seed: $(arg seed)
      max_samples: $(arg max_samples)
