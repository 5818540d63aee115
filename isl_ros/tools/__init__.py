"""Command-line tools (learn, evaluate, batch, launch_graph, the ros2 shim)."""
