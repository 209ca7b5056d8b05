# The 10x12 dynamic world with lidar, random goals and moving obstacles; never stops early.
# python -m qdrl_torchrl.train env=dynamic
name: "dynamic"
kind: turtlebot
gym_id: qdrl_torchrl/TurtlebotDynamic-v0
solved_threshold: null  # no solve criterion: every run trains its full budget
