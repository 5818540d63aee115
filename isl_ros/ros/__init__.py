"""The ROS edge shared by every node: parameter tables, the runtime, graph checks, the arm client.

Algorithms live in plain numpy/scipy modules one level up and import nothing from here.
"""
