# The graph and run metrics at step k, published by the world on /formation/graph.
std_msgs/Header header
# Step index k.
uint64 step
# Simulated time t = k dt (exactly the world's, which the header's stamp rounds to ns).
float64 t
# Run status, one of the constants below.
uint8 status
uint8 STATUS_WAITING_FOR_CERTIFICATE = 0
uint8 STATUS_RUNNING = 1
uint8 STATUS_FINISHED = 2
uint8 STATUS_ABORTED = 3
uint8 STATUS_REFUSED = 4
# Human-readable reason for ABORTED / REFUSED (empty otherwise).
string reason
# Number of agents N.
uint32 n_agents
# The current edge set: edge e joins edge_i[e] < edge_j[e] (1-based) with weight edge_weight[e].
uint32[] edge_i
uint32[] edge_j
float64[] edge_weight
# Whether edge e keeps its uncertain weight G_ij(theta): an edge of E(t0) that has never broken
# (edge_weight is its value at the realised theta). Every other edge was added after t0 and
# weighs 1.
bool[] edge_uncertain
# Whether the current graph is connected.
bool connected
# Smallest inter-agent distance at step k.
float64 min_distance
# Formation error: max over formation edges of |x_i - x_j - tau_ij|.
float64 formation_error
