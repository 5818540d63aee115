# Symmetry discovery (Alg. 3) against a running arm: publishes isl/primary_relations (latched).
# `ros2 run isl_ros learn --symmetries` starts it from this file before the babbler.
#   ros2 launch isl_ros symmetry_discovery.launch.yaml method:=feedback
# The subset of the ROS 2 YAML launch format that isl_ros runs: msgs_doc/cli.md.
launch:
- arg: {name: method, default: profiles, description: 'profiles (Alg. 3, open-loop torque profiles) or feedback (Newton steps on PD holds)'}
- arg: {name: seed, default: '0', description: random seed}
- arg: {name: namespace, default: '', description: namespace of the arm it discovers on (empty = the root namespace)}
- arg: {name: respawn, default: 'true', description: 'start the node process again when it dies (at most 3 times, after 0.5 s)'}
- node:
    pkg: isl_ros
    exec: symmetry_discovery
    name: symmetry_discovery
    namespace: $(var namespace)
    respawn: $(var respawn)
    respawn_delay: 0.5
    respawn_max_retries: 3
    param:
    - {name: method, value: $(var method)}
    - {name: seed, value: $(var seed)}
