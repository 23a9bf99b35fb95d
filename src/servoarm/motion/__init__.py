"""The setpoint generator: profiles (profiles), PTP, LIN, CIRC, path and joint moves (moves), their
geometry (paths), the planner (planner) in its steps (segments, tracking, warping, limits) and the
plan it gives (plan), task files (task), process wrenches (process)."""
