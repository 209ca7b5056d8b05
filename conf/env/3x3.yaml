# The 3x3 world (paper Sec. 3, Fig. envs): the Turtlebot reaches one fixed goal.
# python -m qdrl_torchrl.train env=3x3
name: "3x3"
kind: turtlebot
gym_id: qdrl_torchrl/Turtlebot3x3-v0
solved_threshold: 10.5    # solved: greedy evaluation reward above this
