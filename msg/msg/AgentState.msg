# The state of one agent at one step, published by the world on /formation/agent_I/state.
# header.stamp is the simulation time t_k; header.frame_id is "world".
std_msgs/Header header
# Step index k (0 for the initial state).
uint64 step
# World incarnation: 0 for the run's first world process, one more after each restart from a
# checkpoint. A newer incarnation supersedes every step of an older one (its step may be lower).
uint32 incarnation
# Agent id, 1-based as in the paper.
uint32 id
# Position x_i(t_k), length n (the scenario's dimension).
float64[] position
# Velocity v_i(t_k), length n.
float64[] velocity
