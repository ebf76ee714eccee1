# The current neighbour set N_i(t_k) of agent I with the realised link weights,
# published by the world on /formation/agent_I/neighbors (the sensing/link layer).
std_msgs/Header header
# Step index k.
uint64 step
# World incarnation: 0 for the run's first world process, one more after each restart from a
# checkpoint. A newer incarnation supersedes every step of an older one (its step may be lower).
uint32 incarnation
# Agent id, 1-based.
uint32 id
# Neighbour ids (1-based), strictly increasing.
uint32[] neighbors
# Realised weight G_ij(theta) of each link, same order as neighbors.
float64[] weights
# Agents within the prefetch horizon (1-based, increasing, neighbours included): the agent
# subscribes to their state topics ahead of time so that a new link never waits for discovery.
uint32[] prefetch
