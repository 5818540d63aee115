# The simulated arm alone: joint_states, clock, diagnostics, robot_description, effort_controller/commands
# (and with sim_services the simulator's arm/* requests).
#   ros2 launch isl_ros arm.launch.yaml robot:=3r
#   launch_graph arm.launch.yaml robot:=3r real_time_factor:=0.0 namespace:=arm1
# The subset of the ROS 2 YAML launch format that isl_ros runs: msgs_doc/cli.md.
launch:
- arg: {name: robot, default: 2r, description: 'robot model: 2r, 3r or 4r (a URDF in sim/urdf)'}
- arg: {name: real_time_factor, default: '1.0', description: simulation speed relative to wall time (0.0 = as fast as possible)}
- arg: {name: sim_services, default: 'true', description: 'offer the simulator accelerator topics arm/* (false: only the standard topics)'}
- arg: {name: namespace, default: '', description: namespace of the arm (empty = the root namespace)}
- node:
    pkg: isl_ros
    exec: arm
    name: arm
    namespace: $(var namespace)
    param:
    - {name: robot, value: $(var robot)}
    - {name: real_time_factor, value: $(var real_time_factor)}
    - {name: sim_services, value: $(var sim_services)}
