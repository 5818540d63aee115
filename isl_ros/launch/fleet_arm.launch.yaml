# One arm of a fleet: the arm and its babbler in the namespace of the arm (what `learn --arms K`
# starts K times, namespace arm1 ... armK).  Everything of the arm stays in its namespace
# (joint_states, clock, effort_controller/commands, arm/*, diagnostics, isl/sst, isl/goals);
# the two topics the fleet shares are remapped to the root: the samples go to the one learner on
# /isl/samples (each babbler's replica learns the others' from there) and every replica follows
# the one model on /isl/model.  The learner (learn.launch.yaml's, in the root namespace) serves
# NS/learned_torque for each arm with arm_namespaces:=[arm1, ...].  On another machine:
#   ros2 launch isl_ros fleet_arm.launch.yaml namespace:=arm3 seed:=3      (docs/fleet.md)
# The subset of the ROS 2 YAML launch format that isl_ros runs: msgs_doc/cli.md.
launch:
- arg: {name: namespace, default: arm1, description: 'namespace of this arm (arm1, arm2, ...): unique in the fleet'}
- arg: {name: robot, default: 2r, description: 'robot model: 2r, 3r or 4r (a URDF in sim/urdf)'}
- arg: {name: real_time_factor, default: '1.0', description: simulation speed relative to wall time (0.0 = as fast as possible)}
- arg: {name: mode, default: direction_sampling, description: 'babbling scheme: direction_sampling (no goals needed) or goal_babbling'}
- arg: {name: seed, default: '1', description: 'random seed of the babbler (give each arm its own: they explore differently)'}
- arg: {name: max_samples, default: '0', description: samples this arm's babbler sends before it stops (0 = never)}
- arg: {name: max_samples_scope, default: all, description: "what max_samples counts: all = the fleet's samples on the shared isl/samples (a total: every arm babbles until the learner has it), own = this arm's"}
- arg: {name: tau_home, default: '[0.0]', description: 'torque that holds the home posture (see learn.launch.yaml)'}
- arg: {name: shared, default: '', description: 'namespace of the shared learning topics (empty = the root: /isl/samples, /isl/model)'}
- node:
    pkg: isl_ros
    exec: arm
    name: arm
    namespace: $(var namespace)
    param:
    - {name: robot, value: $(var robot)}
    - {name: real_time_factor, value: $(var real_time_factor)}
- node:
    pkg: isl_ros
    exec: babbler
    name: babbler
    namespace: $(var namespace)
    param:
    - {name: robot, value: $(var robot)}
    - {name: mode, value: $(var mode)}
    - {name: seed, value: $(var seed)}
    - {name: max_samples, value: $(var max_samples)}
    - {name: max_samples_scope, value: $(var max_samples_scope)}
    - {name: tau_home, value: $(var tau_home)}
    remap:
    - {from: isl/samples, to: $(var shared)/isl/samples}
    - {from: isl/model, to: $(var shared)/isl/model}
