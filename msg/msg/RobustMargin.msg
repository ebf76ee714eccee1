# The certified robust margin of the current uncertain graph G(t, theta), published by the
# certifier on /formation/margin (reliable, transient-local, keep-last 1) for G(t0, theta) and
# after every edge event it reads on /formation/edge_events (certifier_node run --margin).
# Edges of E(t0) that never broke keep G_ij(theta); edges added later weigh 1.
std_msgs/Header header
# The step of the edge event (0 for G(t0, theta)) and its time t = step dt.
uint64 step
float64 t
# Whether a lower bound is proven: lambda_2(L(t, theta)) >= lower for every theta in Omega.
bool certified
# The certified lower bound (NaN when nothing was proven).
float64 lower
# The smallest lambda_2 found, at upper_theta: min over Omega <= upper.
float64 upper
float64[] upper_theta
# How it was obtained: cells, sos or disconnected.
string method
# |E(t)|.
uint32 edges
# Wall-clock seconds of this certification.
float64 compute_seconds
# The world's step as last seen by the certifier when it published, minus `step`.
uint64 lag_steps
# The bridges of E(t) (1-based pairs): each one's loss disconnects G for every theta.
uint32[] bridge_i
uint32[] bridge_j
# The links whose loss would drop the certified margin most (1-based pairs), most critical
# first, with the margin certified without each (NaN: not proven).
uint32[] critical_i
uint32[] critical_j
float64[] critical_lower
