"""How a robot moves: its dynamics, the ergodic basis and controller, and the MPC that
steers to a seeking target."""
