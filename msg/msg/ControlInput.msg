# The control input u_i(k) of eq. (16), published by agent I on /formation/agent_I/cmd.
# header.stamp is the simulation time t_k of the state it was computed from.
std_msgs/Header header
# The step k whose states produced this input (lockstep: the world applies it on [t_k, t_k+1)).
uint64 step
# The world incarnation of that state (AgentState.incarnation): the world ignores a command
# of an earlier incarnation (sent before it restarted).
uint32 incarnation
# Agent id, 1-based.
uint32 id
# u_i(k), length n.
float64[] u
