# What the recorder (recorder_node, launch.sh --record) holds, published on
# /formation/recorder/progress whenever it grows. A world started with --record waits, before
# it publishes step k + 1, until step >= k and the graph and status steps reach those of its
# latest graph and status samples: a keep-last-1 sample is then never replaced before the
# recorder has it (formation_record's tracker module says why no start-up wait can promise that).
std_msgs/Header header
# The latest step of which every agent's state, neighbour set and command is recorded (-1: none).
int64 step
# The step of the latest /formation/graph sample recorded (-1: none).
int64 graph_step
# The step of the latest /formation/status sample recorded (-1: none).
int64 status_step
