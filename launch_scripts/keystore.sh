#!/usr/bin/env bash
# Creates (or reuses) an SROS2-layout DDS Security keystore for one scenario:
#
#   DIR/public/{identity_ca,permissions_ca}.cert.pem     the two CA certificates
#   DIR/private/{identity_ca,permissions_ca}.key.pem     their keys (separate keys)
#   DIR/enclaves/governance.{xml,p7s}                     the domain governance, signed
#   DIR/enclaves/formation/{certifier,world,recorder,agent_I}/  one enclave per node, each with
#       key.pem, cert.pem (CN = the enclave path), identity_ca.cert.pem,
#       permissions_ca.cert.pem, governance.p7s, permissions.xml, permissions.p7s
#
# Usage: launch_scripts/keystore.sh DIR SCENARIO [--origin-authentication on|off] [--revoke ENCLAVE]...
#
# --origin-authentication on|off (default on): the governance's RTPS protection,
# ENCRYPT_WITH_ORIGIN_AUTHENTICATION or ENCRYPT. With it, every RTPS-protected message carries
# a MAC for each participant it is for, made with a key only the sender and that participant
# hold, so no member of the team can pass a message of its own off as another member's (an
# agent forging the world's states to another agent); without it a participant's key is one
# key shared with every receiver (docs/security.md, Insiders). The governance is domain-wide
# and signed once: given for an existing keystore whose governance says otherwise, it is an
# error (remove the keystore to recreate it).
#
# --revoke ENCLAVE (certifier, world, recorder or agent_I; repeatable): revokes that enclave's
# certificate. The identity CA's revocation list, DIR/public/crl.pem (openssl ca's database in
# DIR/private/identity_ca.db), is rewritten and copied into every enclave as crl.pem, where the
# nodes find it (rmw_dds_common's optional file): each refuses a peer whose certificate it
# lists at the handshake (RustDDS patch 26), and a node refuses its own at start. The revoked
# enclave is moved to DIR/revoked/ENCLAVE-SERIAL and a new one is made in its place (a new key
# and certificate: the replacement robot's); nothing else is reissued. Give every node the new
# crl.pem: a node that has no list, or an older one, still accepts the revoked certificate.
#
# The agents are those of SCENARIO (`world_node info` prints `n_agents N`). Idempotent: files
# that exist are checked (each certificate against its CA and its dates, each signed document
# against the permissions CA) and reused; only missing ones are created. A file that fails a
# check is an error naming it (exit 2): the script never overwrites a key or a document.
# No grant names how many agents there are (the world's and the recorder's read and write
# every `rt/formation/agent_*/...` topic, an agent reads every agent's state and writes only
# its own commands), so a keystore grows with its team: run it again with a scenario of more
# agents and only the new agents' enclaves are created, none of the others reissued; and it
# serves every scenario of a team of that size or smaller.
#
# Choices, each because of what RustDDS 0.15 (ros2-client's `security` feature) accepts:
# - EC P-256 keys, ECDSA-SHA256 signatures: RustDDS verifies signed documents with
#   ECDSA P-256 only ("RSA-PSS not yet supported").
# - Documents signed as S/MIME multipart/signed, clear text (`openssl smime -sign -text`, the
#   default SMIME output): RustDDS parses exactly that 2-part MIME layout (what SROS2 writes);
#   an `-outform PEM` PKCS#7 blob is refused ("Expected 2-part S/MIME document").
# - Governance: join access control on; RTPS, discovery and liveliness protection ENCRYPT;
#   unauthenticated participants (tools without DDS Security: rclpy's Jazzy wheels have none)
#   allowed, but only as readers of the observation topics (OPEN_TOPICS below: the agents'
#   states and neighbour sets, the graph and its edge events, the robust margins, the status,
#   the markers, /clock, the ROS graph and /rosout), which have no read access control and no data protection but write access
#   control; every other topic (the commands, the certificate, the recorder's progress, the parameter services) has
#   read and write access control and data and metadata ENCRYPT. Needs RustDDS patches 10
#   and 11 (third_party/rustdds/PATCHES.md); the README's Security section says what this
#   protects and what not. RTPS protection with or without origin authentication: see
#   --origin-authentication above.
#   An existing governance.xml is reused as it is; one that differs from this script's is
#   named on stderr (remove the keystore to recreate it).
# - Permissions follow the data flow of the nodes (nodes/src/bin/*) exactly, plus what
#   ros2-client creates for every node (see permissions_xml below).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
die() { echo "keystore.sh: error: $*" >&2; exit 2; }
usage="usage: keystore.sh DIR SCENARIO [--origin-authentication on|off] [--revoke ENCLAVE]..."
[[ $# -ge 2 ]] || die "$usage"
DIR="$1" SCENARIO="$2"
shift 2
REVOKE=()
ORIGIN_AUTHENTICATION="" # empty: not given (the default, or what an existing keystore has)
while [[ $# -gt 0 ]]; do
  case "$1" in
    --origin-authentication)
      [[ "${2:-}" == on || "${2:-}" == off ]] \
        || die "--origin-authentication: expected on or off, got '${2:-}' ($usage)"
      ORIGIN_AUTHENTICATION="$2"
      shift 2
      ;;
    --revoke)
      [[ $# -ge 2 ]] || die "--revoke: an enclave name is missing ($usage)"
      [[ "$2" =~ ^(certifier|world|recorder|agent_[1-9][0-9]*)$ ]] \
        || die "--revoke: '$2' is not an enclave of this keystore (certifier, world, recorder or agent_I)"
      REVOKE+=("$2")
      shift 2
      ;;
    *) die "$1: unknown argument ($usage)" ;;
  esac
done
[[ -f "$SCENARIO" ]] || die "$SCENARIO: no such scenario file"
command -v openssl >/dev/null || die "openssl not found (Debian package openssl)"

WORLD_NODE="${WORLD_NODE:-$ROOT/target/release/world_node}"
[[ -x "$WORLD_NODE" ]] || die "$WORLD_NODE not built (cargo build --release)"
N="$("$WORLD_NODE" info --scenario "$SCENARIO" | awk '$1 == "n_agents" { print $2 }')" \
  || die "$SCENARIO: world_node info refused it"
[[ "$N" =~ ^[0-9]+$ && "$N" -ge 1 ]] || die "$SCENARIO: world_node info printed no n_agents"

DAYS=3650 # certificates and grants: ten years from creation
ORIGIN_DEFAULT=on # --origin-authentication when not given (docs/decisions.md, Origin authentication by default)
umask 077
mkdir -p "$DIR/public" "$DIR/private" "$DIR/enclaves"

# --- CAs -----------------------------------------------------------------------------------

new_key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

# A self-signed CA certificate `public/NAME.cert.pem` with key `private/NAME.key.pem`.
ensure_ca() {
  local name="$1" cn="$2" key="$DIR/private/$1.key.pem" cert="$DIR/public/$1.cert.pem"
  if [[ -f "$cert" ]]; then
    [[ -f "$key" ]] || die "$key: missing (the CA certificate $cert exists)"
    check_dates "$cert"
    return
  fi
  [[ -f "$key" ]] || new_key "$key"
  openssl req -x509 -new -key "$key" -sha256 -days "$DAYS" -subj "/CN=$cn" \
    -addext basicConstraints=critical,CA:true -addext keyUsage=critical,keyCertSign,cRLSign \
    -out "$cert" 2>/dev/null || die "$cert: openssl could not create it"
}

# Refuses a certificate outside its validity period.
check_dates() {
  openssl x509 -in "$1" -noout -checkend 0 >/dev/null 2>&1 || die "$1: expired or unreadable"
  local nb; nb="$(openssl x509 -in "$1" -noout -startdate | cut -d= -f2)"
  [[ "$(date -d "$nb" +%s)" -le "$(date +%s)" ]] || die "$1: not valid before $nb"
}

# --- documents -----------------------------------------------------------------------------

sign() { # sign XML P7S: S/MIME multipart/signed by the permissions CA
  openssl smime -sign -text -md sha256 -in "$1" -out "$2" \
    -signer "$DIR/public/permissions_ca.cert.pem" -inkey "$DIR/private/permissions_ca.key.pem" \
    || die "$2: openssl could not sign $1"
}

verify_signed() { # P7S: signed by the permissions CA, content intact
  openssl smime -verify -in "$1" -CAfile "$DIR/public/permissions_ca.cert.pem" \
    -purpose any -out /dev/null 2>/dev/null \
    || die "$1: its signature does not verify against $DIR/public/permissions_ca.cert.pem"
}

ensure_signed() { # XML P7S
  if [[ -f "$2" ]]; then verify_signed "$2"; else sign "$1" "$2"; fi
}

# A topic rule: EXPR OPEN. OPEN=1, an observation topic: readable by anyone, tools without DDS
# Security included (discovery, liveliness and data unprotected, read access control off),
# but write access control on, so only a writer with a grant matches. OPEN=0, protected:
# discovery and liveliness on the secure endpoints, read and write access control, metadata
# and data ENCRYPT.
topic_rule() {
  local expr="$1" open="$2" p=true ac_read=true kind=ENCRYPT
  if [[ "$open" -eq 1 ]]; then p=false ac_read=false kind=NONE; fi
  cat <<EOF
        <topic_rule>
          <topic_expression>$expr</topic_expression>
          <enable_discovery_protection>$p</enable_discovery_protection>
          <enable_liveliness_protection>$p</enable_liveliness_protection>
          <enable_read_access_control>$ac_read</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>$kind</metadata_protection_kind>
          <data_protection_kind>$kind</data_protection_kind>
        </topic_rule>
EOF
}

# The observation topics (README, Security): what the world publishes for its agents and for
# tools, the ROS graph and the logs. Everything else, the commands and the certificate among
# it, is protected (the last rule, `*`; rules match in order, the first match counts).
OPEN_TOPICS=('rt/formation/agent_*/state' 'rt/formation/agent_*/neighbors' rt/formation/graph
  rt/formation/status rt/formation/markers rt/formation/edge_events rt/formation/margin rt/tf
  rt/tf_static rt/clock ros_discovery_info rt/rosout)

governance_xml() { # RTPS_PROTECTION: ENCRYPT or ENCRYPT_WITH_ORIGIN_AUTHENTICATION
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170801/omg_shared_ca_domain_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>232</max></id_range>
      </domains>
      <allow_unauthenticated_participants>true</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>$RTPS_PROTECTION</rtps_protection_kind>
      <topic_access_rules>
EOF
  local t
  for t in "${OPEN_TOPICS[@]}"; do topic_rule "$t" 1; done
  topic_rule '*' 0
  cat <<'EOF'
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
}

topics_xml() { # DDS topic names, one <topic> each
  local t
  for t in "$@"; do printf '          <topic>%s</topic>\n' "$t"; done
}

# The grant of enclave NODE (e.g. /formation/world), publishing PUB (space-separated DDS
# topic names) and subscribing SUB. Every node also gets what ros2-client creates on its own
# (ros2-client 0.12 `Context`/`Node`/`Spinner`): the ROS graph topic `ros_discovery_info`
# (written and read by every participant), `rt/rosout` and `rt/parameter_events` (written),
# `rt/clock` (read by the spinner's sim-time reader, in every node, not only the world's
# readers), and its own parameter services `rq/NODE/*Request` (read) and `rr/NODE/*Reply`
# (written). DDS names: a ROS topic /a/b is `rt/a/b`.
permissions_xml() {
  local node="$1" pub="$2" sub="$3" nb na
  local -
  set -f # the topic lists hold patterns (rt/formation/agent_*/state): no pathname expansion
  nb="$(date -u +%Y-%m-%dT%H:%M:%S)"
  na="$(date -u -d "+$DAYS days" +%Y-%m-%dT%H:%M:%S)"
  # shellcheck disable=SC2086
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170801/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$node">
      <subject_name>CN=$node</subject_name>
      <validity>
        <not_before>$nb</not_before>
        <not_after>$na</not_after>
      </validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
        <publish>
          <topics>
$(topics_xml ros_discovery_info rt/rosout rt/parameter_events "rr${node}/*Reply" $pub)
          </topics>
        </publish>
        <subscribe>
          <topics>
$(topics_xml ros_discovery_info rt/clock "rq${node}/*Request" $sub)
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
}

# The data flow (nodes/src/bin/*, topic table in ros/src/lib.rs `topics`). An agent's topics
# go by pattern, so that no grant depends on the team's size (see the top).
AGENTS=rt/formation/agent_*
pub_of() {
  case "$1" in
    # The certifier's robust margins (--margin), from the world's edge events.
    certifier) echo "rt/formation/certificate rt/formation/margin" ;;
    # The world relays the certificate it accepted, latched (world_node run.rs), so it
    # publishes the certificate topic too; and the live markers (every run creates that
    # writer, whether or not anyone views them), with their transforms (/tf, /tf_static).
    world) echo "$AGENTS/state $AGENTS/neighbors rt/formation/graph rt/formation/certificate rt/formation/status rt/clock rt/formation/markers rt/tf rt/tf_static rt/formation/edge_events" ;;
    # The recorder reads (recorder_node subscribe_all) and writes only its progress, which
    # the world waits for in lockstep.
    recorder) echo "rt/formation/recorder/progress" ;;
    agent_*) echo "rt/formation/$1/cmd" ;;
  esac
}
sub_of() {
  case "$1" in
    certifier) echo "rt/formation/status rt/formation/edge_events" ;;
    world) echo "$AGENTS/cmd rt/formation/certificate rt/formation/margin rt/formation/recorder/progress" ;;
    recorder) echo "$AGENTS/state $AGENTS/neighbors $AGENTS/cmd rt/formation/certificate rt/formation/graph rt/formation/status rt/formation/markers rt/tf rt/tf_static rt/rosout" ;;
    # An agent reads its own state and neighbour set and the states of the agents of its
    # prefetch list, which can be any agent as the team moves.
    agent_*) echo "$AGENTS/state rt/formation/$1/neighbors rt/formation/certificate rt/formation/status" ;;
  esac
}

# --- enclaves ------------------------------------------------------------------------------

ensure_enclave() {
  local name="$1" node="/formation/$1" e="$DIR/enclaves/formation/$1"
  mkdir -p "$e"
  if [[ -f "$e/cert.pem" ]]; then
    [[ -f "$e/key.pem" ]] || die "$e/key.pem: missing (its certificate exists)"
    openssl verify -CAfile "$DIR/public/identity_ca.cert.pem" "$e/cert.pem" >/dev/null 2>&1 \
      || die "$e/cert.pem: not signed by $DIR/public/identity_ca.cert.pem (or expired)"
  else
    [[ -f "$e/key.pem" ]] || new_key "$e/key.pem"
    # -subj separates fields with '/': the slashes of the enclave path are escaped.
    openssl req -new -key "$e/key.pem" -subj "/CN=${node//\//\\/}" -out "$e/cert.csr" 2>/dev/null \
      || die "$e/cert.csr: openssl could not create it"
    openssl x509 -req -in "$e/cert.csr" -CA "$DIR/public/identity_ca.cert.pem" \
      -CAkey "$DIR/private/identity_ca.key.pem" -CAcreateserial -sha256 -days "$DAYS" \
      -out "$e/cert.pem" 2>/dev/null || die "$e/cert.pem: openssl could not sign it"
    rm -f "$e/cert.csr"
  fi
  cp_same "$DIR/public/identity_ca.cert.pem" "$e/identity_ca.cert.pem"
  cp_same "$DIR/public/permissions_ca.cert.pem" "$e/permissions_ca.cert.pem"
  cp_same "$DIR/enclaves/governance.p7s" "$e/governance.p7s"
  # The revocation list only grows: the newest replaces what an enclave has.
  if [[ -f "$DIR/public/crl.pem" ]]; then cp "$DIR/public/crl.pem" "$e/crl.pem"; fi
  if [[ ! -f "$e/permissions.p7s" ]]; then
    permissions_xml "$node" "$(pub_of "$name")" "$(sub_of "$name")" >"$e/permissions.xml"
  else
    # Reused as it is (a keystore is the user's): say when this version would grant
    # something else, e.g. a topic added since (the node is then refused that topic).
    # (The validity dates differ by construction: compared without them.)
    local undated='/<not_before>\|<not_after>/d'
    permissions_xml "$node" "$(pub_of "$name")" "$(sub_of "$name")" | sed "$undated" \
      | cmp -s - <(sed "$undated" "$e/permissions.xml") \
      || echo "keystore.sh: warning: $e/permissions.xml differs from this version's permissions for $node (reused as it is; remove $DIR to recreate the keystore)" >&2
  fi
  ensure_signed "$e/permissions.xml" "$e/permissions.p7s"
}

# --- revocation ----------------------------------------------------------------------------

# openssl ca's configuration for the identity CA's revocation list (no certificate is issued
# through it: its database holds the revoked ones only).
CA_DB="$DIR/private/identity_ca.db"
ca_config() {
  printf '[ca]\ndefault_ca = identity\n[identity]\ndatabase = %s/index.txt\ncrlnumber = %s/crlnumber\ndefault_md = sha256\ndefault_crl_days = %s\n' \
    "$CA_DB" "$CA_DB" "$DAYS"
}

ca_cmd() { # openssl ca ARGS... as the identity CA
  openssl ca -config <(ca_config) -cert "$DIR/public/identity_ca.cert.pem" \
    -keyfile "$DIR/private/identity_ca.key.pem" "$@"
}

# Revokes enclave NAME's certificate and moves the enclave aside (module comment, --revoke).
revoke_enclave() {
  local name="$1" e="$DIR/enclaves/formation/$1" serial
  [[ -f "$e/cert.pem" ]] || die "--revoke $name: no enclave $e (nothing to revoke)"
  serial="$(openssl x509 -in "$e/cert.pem" -noout -serial | cut -d= -f2)" \
    || die "$e/cert.pem: unreadable"
  mkdir -p "$CA_DB" "$DIR/revoked"
  [[ -f "$CA_DB/index.txt" ]] || : >"$CA_DB/index.txt"
  [[ -f "$CA_DB/crlnumber" ]] || echo 01 >"$CA_DB/crlnumber"
  ca_cmd -revoke "$e/cert.pem" >/dev/null 2>&1 || die "$e/cert.pem: openssl ca could not revoke it"
  mv "$e" "$DIR/revoked/$name-$serial"
  echo "keystore.sh: revoked /formation/$name (serial $serial); its enclave is now $DIR/revoked/$name-$serial, a new one is made" >&2
}

write_crl() {
  ca_cmd -gencrl -out "$DIR/public/crl.pem" 2>/dev/null \
    || die "$DIR/public/crl.pem: openssl ca could not write it"
}

# Copies SRC to DST, or checks that DST is the same file already.
cp_same() {
  if [[ -f "$2" ]]; then cmp -s "$1" "$2" || die "$2: differs from $1"; else cp "$1" "$2"; fi
}

ensure_ca identity_ca "formation identity CA"
ensure_ca permissions_ca "formation permissions CA"
# The RTPS protection: as asked, else as the existing governance has it, else the default.
rtps_protection_of() { # GOVERNANCE_XML
  sed -n 's:.*<rtps_protection_kind>\(.*\)</rtps_protection_kind>.*:\1:p' "$1"
}
existing=""
if [[ -f "$DIR/enclaves/governance.xml" ]]; then
  existing="$(rtps_protection_of "$DIR/enclaves/governance.xml")"
fi
asked="$ORIGIN_AUTHENTICATION"
[[ -n "$asked" || -n "$existing" ]] || asked="$ORIGIN_DEFAULT"
case "$asked" in
  on) RTPS_PROTECTION=ENCRYPT_WITH_ORIGIN_AUTHENTICATION ;;
  off) RTPS_PROTECTION=ENCRYPT ;;
  *) RTPS_PROTECTION="$existing" ;; # not asked: what the keystore has
esac
if [[ -f "$DIR/enclaves/governance.xml" ]]; then
  [[ "$existing" == "$RTPS_PROTECTION" ]] \
    || die "--origin-authentication $ORIGIN_AUTHENTICATION: $DIR/enclaves/governance.xml has rtps_protection_kind '$existing', not $RTPS_PROTECTION (the governance is signed once for the whole keystore; remove $DIR to recreate it)"
  governance_xml | cmp -s - "$DIR/enclaves/governance.xml" \
    || echo "keystore.sh: warning: $DIR/enclaves/governance.xml differs from this version's governance (reused as it is; remove $DIR to recreate the keystore)" >&2
else
  governance_xml >"$DIR/enclaves/governance.xml"
fi
ensure_signed "$DIR/enclaves/governance.xml" "$DIR/enclaves/governance.p7s"
for name in "${REVOKE[@]}"; do revoke_enclave "$name"; done
[[ ${#REVOKE[@]} -eq 0 ]] || write_crl
ensure_enclave certifier
ensure_enclave world
ensure_enclave recorder
for ((i = 1; i <= N; i++)); do ensure_enclave "agent_$i"; done
rm -f "$DIR/public/identity_ca.cert.srl"
echo "keystore $DIR: enclaves certifier, world, recorder, agent_1..agent_$N ($((N + 3)) checked or created)"
