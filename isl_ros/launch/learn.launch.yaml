# The learning graph: arm + learner + babbler (what `ros2 run isl_ros learn` starts, with its
# per-run parameters added: goals, joint names, tau_home, the model file, ...).
#   ros2 launch isl_ros learn.launch.yaml robot:=3r tau_home:=[0.0,0.0,0.6]
#   launch_graph learn.launch.yaml --in-process
# The subset of the ROS 2 YAML launch format that isl_ros runs: msgs_doc/cli.md.
launch:
- arg: {name: robot, default: 2r, description: 'robot model: 2r, 3r or 4r, passed to the arm, the learner and the babbler (their per-robot defaults: isl_ros/defaults.py)'}
- arg: {name: real_time_factor, default: '1.0', description: simulation speed relative to wall time (0.0 = as fast as possible)}
- arg: {name: learner, default: llm, description: regressor of the learner node (llm or trig)}
- arg: {name: mode, default: direction_sampling, description: 'babbling scheme: direction_sampling (no goals needed) or goal_babbling'}
- arg: {name: seed, default: '0', description: random seed of the babbler}
- arg: {name: max_samples, default: '0', description: samples the babbler sends before it stops (0 = never)}
- arg: {name: tau_home, default: '[0.0]', description: 'torque that holds the home posture (Alg. 1 input), for the learner and the babbler: 2r [0.0], 3r and 4r [0.0, 0.0, 0.6] and [0.0, 0.0, 0.0, 0.6] (with [0.0] their elbows fold into a limit)'}
- arg: {name: namespace, default: '', description: namespace of the whole graph (empty = the root namespace)}
- arg: {name: respawn, default: 'true', description: 'start a node process again when it dies (at most 3 times each, after respawn_delay); the learner resumes from its model file'}
- arg: {name: respawn_delay, default: '0.5', description: seconds between a node process dying and its respawn}
- node:
    pkg: isl_ros
    exec: arm
    name: arm
    namespace: $(var namespace)
    respawn: $(var respawn)
    respawn_delay: $(var respawn_delay)
    respawn_max_retries: 3
    param:
    - {name: robot, value: $(var robot)}
    - {name: real_time_factor, value: $(var real_time_factor)}
- node:
    pkg: isl_ros
    exec: learner
    name: learner
    namespace: $(var namespace)
    respawn: $(var respawn)
    respawn_delay: $(var respawn_delay)
    respawn_max_retries: 3
    param:
    - {name: robot, value: $(var robot)}
    - {name: learner, value: $(var learner)}
    - {name: tau_home, value: $(var tau_home)}
# Direction Sampling needs no predefined goals; for Goal Babbling on the paper's Table 1
# targets use `ros2 run isl_ros learn` (it computes the goals and adds them as a parameter).
- node:
    pkg: isl_ros
    exec: babbler
    name: babbler
    namespace: $(var namespace)
    respawn: $(var respawn)
    respawn_delay: $(var respawn_delay)
    respawn_max_retries: 3
    param:
    - {name: robot, value: $(var robot)}
    - {name: mode, value: $(var mode)}
    - {name: seed, value: $(var seed)}
    - {name: max_samples, value: $(var max_samples)}
    - {name: tau_home, value: $(var tau_home)}
