# The 5x5 world (paper Sec. 3, Fig. envs): the Turtlebot reaches one fixed goal.
# python -m qdrl_torchrl.train env=5x5
name: "5x5"
kind: turtlebot
gym_id: qdrl_torchrl/Turtlebot5x5-v0
solved_threshold: 10.0    # solved: greedy evaluation reward above this
