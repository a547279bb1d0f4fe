name: fmm
lookahead: 1.5  # [m] farthest path point the agent heads for (in a clear straight line)
turn_angle: 30.0  # [deg] the env's turn step (habitat ObjectNav: 30)
forward_tolerance: 18.0  # [deg] move forward while the look-ahead point is within this of the heading
recovery_turns: 2  # turns after a blocked move before trying forward again
