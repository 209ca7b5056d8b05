# The 4x4 world (paper Sec. 3, Fig. envs): the Turtlebot reaches one fixed goal.
# python -m qdrl_torchrl.train env=4x4
name: "4x4"
kind: turtlebot
gym_id: qdrl_torchrl/Turtlebot4x4-v0
solved_threshold: 11.0    # solved: greedy evaluation reward above this
