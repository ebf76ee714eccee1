# Sourced by launch.sh: separate hosts on one LAN (--hosts) and link impairments (--impair),
# inside the run's own network namespace (launch.sh --isolated), with iproute2 and iptables.
#
# --hosts: the run's namespace holds a bridge, fbr0 (10.77.255.254/16), the LAN. Each process
# starts in a network namespace of its own (`unshare --net`, so the namespace ends with the
# process and nothing is left behind), gets a veth pair whose other end joins the bridge, the
# address 10.77.0.K/16 on eth0 and the multicast route, and only then execs the node: it talks
# to the others as a machine on the same LAN would (multicast discovery across the bridge).
#
# --impair "loss P% delay D [J] duplicate P% reorder P%", as netem would take it: iptables rules
# in every host (eth0 with --hosts, lo without). Loss: `-m statistic --mode random
# --probability` drops packets as they arrive (INPUT), so the sender never learns of it, as on
# a real network; a DROP on OUTPUT would fail the sender's sendto with EPERM, which RustDDS
# takes for a congested socket (that method measured 9 steps/s at 1% loss where silent loss
# gives far more). Duplicates: TEE clones a packet as it leaves (POSTROUTING) to a gateway that
# delivers the copy too: the bridge, which forwards it (unicast only; multicast copies stay at
# the bridge), or 127.0.0.1 on lo. Delay, jitter and reordering (the kernel here has no
# sch_netem): an NFQUEUE rule after the loss rule hands each arriving packet to `link_impair`
# (the netem crate), which holds it D +- J (uniform) and accepts it then; reorder P% sends
# that share at once, past the delayed ones (netem's meaning; it needs a delay). One handler
# per host, started before its rule (no packet meets a queue nobody reads) and ended with the
# host's node.

HOSTS_BRIDGE=fbr0
HOSTS_GATEWAY=10.77.255.254
IMPAIR_LOSS="" IMPAIR_DUP="" IMPAIR_DELAY_US="" IMPAIR_JITTER_US=0 IMPAIR_REORDER=0

# A percentage word as a probability in [0, 1); dies naming the impairment.
impair_probability() { # key value
  [[ "$2" =~ ^([0-9]+(\.[0-9]+)?)%$ ]] \
    || die "--impair: $1: expected a percentage like 5%, got '$2'"
  awk -v p="${BASH_REMATCH[1]}" 'BEGIN { exit !(p >= 0 && p < 100) }' \
    || die "--impair: $1: $2 is not in [0%, 100%)"
  awk -v p="${BASH_REMATCH[1]}" 'BEGIN { printf "%.6f", p / 100 }'
}

# A time word (2ms, 500us, 0.1s) in whole microseconds, at most 10 s; fails when it is not one.
impair_microseconds() { # value
  [[ "$1" =~ ^([0-9]+(\.[0-9]+)?)(us|ms|s)$ ]] || return 1
  awk -v v="${BASH_REMATCH[1]}" -v unit="${BASH_REMATCH[3]}" 'BEGIN {
    us = v * (unit == "s" ? 1e6 : unit == "ms" ? 1e3 : 1)
    if (us > 1e7) exit 1
    printf "%d", us + 0.5 }'
}

# Parses --impair's text into IMPAIR_LOSS / IMPAIR_DUP / IMPAIR_REORDER (probabilities) and
# IMPAIR_DELAY_US / IMPAIR_JITTER_US; dies naming the field.
impair_parse() { # text
  local words=($1) i=0 key value
  while [[ $i -lt ${#words[@]} ]]; do
    key="${words[$i]}" value="${words[$((i + 1))]:-}"
    case "$key" in
      loss) IMPAIR_LOSS="$(impair_probability loss "$value")" || exit 2; i=$((i + 2)) ;;
      duplicate) IMPAIR_DUP="$(impair_probability duplicate "$value")" || exit 2; i=$((i + 2)) ;;
      reorder) IMPAIR_REORDER="$(impair_probability reorder "$value")" || exit 2; i=$((i + 2)) ;;
      delay)
        IMPAIR_DELAY_US="$(impair_microseconds "$value")" \
          || die "--impair: delay: expected a time like 2ms (at most 10s), got '$value'"
        i=$((i + 2))
        # An optional second time: the jitter.
        if IMPAIR_JITTER_US="$(impair_microseconds "${words[$i]:-}")"; then
          ((IMPAIR_JITTER_US <= IMPAIR_DELAY_US)) \
            || die "--impair: delay: the jitter ${words[$i]} exceeds the delay $value"
          i=$((i + 1))
        else
          IMPAIR_JITTER_US=0
        fi ;;
      *) die "--impair: unknown impairment '$key' (loss P%, delay D [J], duplicate P%, reorder P%)" ;;
    esac
  done
  [[ "$IMPAIR_REORDER" == 0 || -n "$IMPAIR_DELAY_US" ]] \
    || die "--impair: reorder: needs a delay (reordered packets overtake delayed ones)"
  [[ -n "$IMPAIR_LOSS$IMPAIR_DUP$IMPAIR_DELAY_US" ]] || die "--impair: nothing to apply in '$1'"
}

# The impairment rules for packets through `dev`, in the current namespace; TEE's copies go
# through `gateway`.
impair_apply() { # dev gateway
  local dev="$1" gateway="$2"
  if [[ -n "$IMPAIR_DUP" ]]; then
    iptables -t mangle -A POSTROUTING -o "$dev" -m statistic --mode random \
      --probability "$IMPAIR_DUP" -j TEE --gateway "$gateway"
  fi
  if [[ -n "$IMPAIR_LOSS" ]]; then
    iptables -A INPUT -i "$dev" -m statistic --mode random --probability "$IMPAIR_LOSS" -j DROP
  fi
}

# With a delay: starts `link_impair` (its parent is this shell, or the node it execs: the
# handler ends with it) and, once it has bound queue 0, queues every packet arriving on `dev`
# (after impair_apply's loss rule: a lost packet is not delayed).
impair_delay_start() { # dev link_impair
  [[ -n "$IMPAIR_DELAY_US" ]] || return 0
  local dev="$1" handler="$2" ready="" fd
  exec {fd}< <(exec "$handler" --queue 0 --delay-us "$IMPAIR_DELAY_US" \
    --jitter-us "$IMPAIR_JITTER_US" --reorder "$IMPAIR_REORDER" --seed "$RANDOM")
  read -r -t 10 ready <&"$fd"
  exec {fd}<&-
  [[ "$ready" == "ready queue 0" ]] || return 1
  iptables -A INPUT -i "$dev" -j NFQUEUE --queue-num 0
}

# The LAN: the bridge in the run's namespace, forwarding on (for TEE's copies).
hosts_lan_up() {
  # Multicast floods to every port (no IGMP snooping querier on this LAN).
  ip link add "$HOSTS_BRIDGE" type bridge mcast_snooping 0
  ip addr add "$HOSTS_GATEWAY/16" dev "$HOSTS_BRIDGE"
  ip link set "$HOSTS_BRIDGE" up
  sysctl -qw net.ipv4.ip_forward=1
}

# The command line that runs `command...` as host number `k` (in HOST_CMD): the process
# enters a network namespace of its own (`unshare --net`, which execs), creates its veth pair
# from the run's namespace (that of its parent, the supervisor: nsenter), takes its address,
# the multicast route and the impairments, and then execs the node, so the node keeps the pid
# the supervisor started (and is its child: signals, exit codes and PR_SET_PDEATHSIG as
# without --hosts).
host_command() { # k command...
  local k="$1"; shift
  local boot
  boot="$(declare -f impair_apply impair_delay_start)"
  boot+="
    set -e
    k=\$1; shift
    veth=fh\$k
    run_ns() { nsenter --net=/proc/\$PPID/ns/net -- \"\$@\"; }
    # A veth of an earlier incarnation goes with its namespace; make sure it has.
    run_ns ip link del \"\$veth\" 2>/dev/null || true
    run_ns ip link add \"\$veth\" type veth peer name eth0 netns /proc/\$\$/ns/net
    run_ns ip link set \"\$veth\" master $HOSTS_BRIDGE up
    ip link set lo up
    ip addr add 10.77.\$((k / 250)).\$((k % 250 + 1))/16 dev eth0
    ip link set eth0 multicast on up
    ip route add 224.0.0.0/4 dev eth0
    IMPAIR_LOSS='$IMPAIR_LOSS' IMPAIR_DUP='$IMPAIR_DUP'
    IMPAIR_DELAY_US='$IMPAIR_DELAY_US' IMPAIR_JITTER_US=$IMPAIR_JITTER_US IMPAIR_REORDER=$IMPAIR_REORDER
    [[ -z \"\$IMPAIR_LOSS\$IMPAIR_DUP\" ]] || impair_apply eth0 $HOSTS_GATEWAY
    # The delay handler runs in the host's namespace, a child of what becomes the node.
    impair_delay_start eth0 $(printf %q "$BIN/link_impair") \\
      || { echo 'launch.sh: host: link_impair did not start' >&2; exit 1; }
    set +e
    exec \"\$@\"
  "
  HOST_CMD=(unshare --net -- bash -c "$boot" "host_$k" "$k" "$@")
}
