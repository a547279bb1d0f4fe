name: fmm
lookahead: 1.5  # [m] farthest path point the agent heads for (in a clear straight line)
forward_tolerance: 0.6  # [turn steps] move forward while the look-ahead point is within this of the heading (0.6 x 30 deg = 18 deg)
recovery_turns: 2  # turns after a blocked move before trying forward again
# The turn angle and the forward step are the env's (env.task_spec()): nothing here copies them.
