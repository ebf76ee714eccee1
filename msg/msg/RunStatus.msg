# The run's status, published by the world on /formation/status whenever it changes
# (reliable, transient-local: a late joiner gets the current one). Agents and the certifier
# read only this to know when the run is over; /formation/graph carries the same status with
# the edges and metrics, for tools.
std_msgs/Header header
# Step index k at the change.
uint64 step
# One of the constants below (the same values as GraphState's).
uint8 status
uint8 STATUS_WAITING_FOR_CERTIFICATE = 0
uint8 STATUS_RUNNING = 1
uint8 STATUS_FINISHED = 2
uint8 STATUS_ABORTED = 3
uint8 STATUS_REFUSED = 4
# Human-readable reason for ABORTED / REFUSED (empty otherwise).
string reason
# The certificate's verdict once the world has one (certified, refuted, inconclusive; empty
# before): a process that ends on REFUSED exits with its code (4 refuted, 6 inconclusive).
string verdict
# True once a robust margin on /formation/margin was not proven positive (launch.sh --margin):
# the theory's assumptions failed somewhere (an uncertified start, a graph that broke apart).
bool margin_not_positive
