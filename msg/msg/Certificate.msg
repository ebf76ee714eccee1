# The connectivity certificate of the initial uncertain topology (Section III.A),
# published once by the certifier on /formation/certificate (reliable, transient-local).
std_msgs/Header header
# Scenario name.
string scenario
# SHA-256 (hex) of the scenario file certified: a node ignores a certificate whose digest is
# not its own scenario's (it is not this run's certificate).
string scenario_digest
# True when G(t0, theta) is certified connected on all of Omega; control is gated on it.
bool certified
# Short verdict, e.g. "certified" or "refuted".
string verdict
# Why it was refused (empty when certified).
string reason
# The certified margin c* (eq. 12); NaN when none.
float64 c_star
# A certified lower bound and a sampled upper bound on the margin quantity named by
# margin_quantity (the paper's formulation: min over Omega of lambda_2(L(theta)); the
# structured one: min over Omega of lambda_min of the grounded Laplacian, which is below
# lambda_2 and whose sampled upper bound is not an upper bound on lambda_2); NaN when unknown.
float64 lambda_lower_bound
float64 lambda_upper_bound
# What lambda_lower_bound and lambda_upper_bound bound, in words.
string margin_quantity
# A lower bound on min over Omega of lambda_2(L(theta)) whichever the formulation; NaN when
# unknown.
float64 lambda2_lower_bound
# A theta where connectivity fails (empty when none) and lambda_2 there (NaN when none).
float64[] witness_theta
float64 witness_lambda
# The conic solver's status.
string solver_status
# The process exit code that goes with this verdict (0 certified).
int32 exit_code
# The whole certificate report as JSON.
string report_json
