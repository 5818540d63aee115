# Just the simulated arm.
#   ros2 launch isl_ros arm.yaml robot:=3r
#   launch_graph arm.yaml robot:=3r real_time_factor:=0.0
# Format: msgs_doc/cli.md ("Graph files").
description: the simulated arm alone (publishes /joint_states and /clock)
arguments:
  robot:
    default: 2r
    description: robot model (a URDF in sim/urdf)
  real_time_factor:
    default: 1.0
    description: simulation speed relative to wall time (0.0 = as fast as possible)
nodes:
  - executable: arm
    name: arm
    parameters:
      robot: $(arg robot)
      real_time_factor: $(arg real_time_factor)
