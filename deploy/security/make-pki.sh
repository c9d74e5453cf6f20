#!/usr/bin/env bash
# Generates the DDS Security PKI of the gaze controller with openssl: an
# identity CA and a permissions CA (EC P-256 key + self-signed certificate
# each), one identity (key + certificate signed by the identity CA) per
# service, the governance document and one permissions document per
# identity, both signed (S/MIME) by the permissions CA, as Cyclone DDS's
# security plugins expect. Validity dates are fixed (not "now + N days"), so
# that two runs give documents with the same rules and dates.
#
#   deploy/security/make-pki.sh OUTDIR [--force] [--org NAME] [--identity NAME:ROLE]...
#
#   OUTDIR               created; refused if it already holds a PKI (unless --force)
#   --force              replace an existing PKI in OUTDIR (new keys!)
#   --org NAME           O= of every certificate subject (default: GazeRobot; letters, digits, - _ .)
#   --identity NAME:ROLE one more identity with the permissions of ROLE, e.g.
#                        gaze_controller_2:gaze_controller for a standby controller on another computer
#
# Identities made by default (ROLE = NAME): vision_gateway, gaze_controller,
# servo_gateway, gaze_monitor (the four services); bench (bench/ping and
# bench/pong only, for tests/bench_dds_hop.cpp); intruder (a test identity:
# valid certificate, may only use the harmless topic test/harmless).
#
# OUTDIR afterwards (docs/SECURITY.md says what goes where on the robot):
#   identity_ca.pem  permissions_ca.pem    the two CA certificates (public)
#   governance.xml   governance.p7s        the governance document, plain and signed
#   NAME/cert.pem NAME/key.pem             the identity of NAME (key: mode 600)
#   NAME/permissions.xml NAME/permissions.p7s
#   private/                               the CA keys and openssl's CA database:
#                                          keep offline, never copy to the robot
# The rules themselves are in deploy/security/rules.sh.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=rules.sh
. "$here/rules.sh"

usage() { sed -n '2,30p' "$0" | sed 's/^# \{0,1\}//'; }
out="" force=0 org=GazeRobot extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --force) force=1; shift ;;
    --org) org=$2; shift 2 ;;
    --identity) extra+=("$2"); shift 2 ;;
    -h|--help) usage; exit 0 ;;
    -*) echo "make-pki.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) [ -z "$out" ] || { echo "make-pki.sh: one OUTDIR only (got '$out' and '$1')" >&2; exit 2; }; out=$1; shift ;;
  esac
done
[ -n "$out" ] || { usage >&2; exit 2; }
[[ "$org" =~ ^[A-Za-z0-9._-]+$ ]] || { echo "make-pki.sh: --org: expected letters, digits, '-', '_' or '.', got '$org'" >&2; exit 2; }
command -v openssl >/dev/null || { echo "make-pki.sh: openssl not found (apt-get install openssl)" >&2; exit 2; }

identities=()  # "NAME:ROLE"
for r in vision_gateway gaze_controller servo_gateway gaze_monitor application bench intruder; do identities+=("$r:$r"); done
for e in "${extra[@]}"; do
  name=${e%%:*} role=${e#*:}
  [[ "$e" == *:* && "$name" =~ ^[A-Za-z0-9_-]+$ ]] || { echo "make-pki.sh: --identity: expected NAME:ROLE, got '$e'" >&2; exit 2; }
  role_known "$role" || { echo "make-pki.sh: --identity $e: unknown role '$role' (expected one of: $GAZE_ROLES)" >&2; exit 2; }
  identities+=("$e")
done

if [ -e "$out/identity_ca.pem" ] && [ $force = 0 ]; then
  echo "make-pki.sh: $out already holds a PKI (use --force to replace it: every key changes)" >&2
  exit 2
fi
umask 077
mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -rf "$out/private" "$out/identity_ca.pem" "$out/permissions_ca.pem" "$out/governance.xml" "$out/governance.p7s"
for e in "${identities[@]}"; do rm -rf "${out:?}/${e%%:*}"; done
mkdir -p "$out/private"

# Fixed validity of every certificate and document (UTC). Long enough for
# a robot's life; renew by running this script again and redeploying.
not_before=20240101000000Z not_after=20491231235959Z
xml_not_before=2024-01-01T00:00:00 xml_not_after=2049-12-31T23:59:59

# A minimal `openssl ca` setup: the only openssl command that takes explicit
# start and end dates (openssl 3.0's `x509 -req` only has -days).
ca_conf() {  # ca_conf NAME -> path of its openssl.cnf
  local d="$out/private/$1"
  mkdir -p "$d/issued"
  : > "$d/index.txt"
  echo 1000 > "$d/serial"
  cat > "$d/openssl.cnf" <<CNF
[ ca ]
default_ca = this_ca
[ this_ca ]
dir = $d
database = \$dir/index.txt
new_certs_dir = \$dir/issued
serial = \$dir/serial
default_md = sha256
policy = any
unique_subject = no
copy_extensions = none
email_in_dn = no
[ any ]
countryName = optional
organizationName = optional
commonName = supplied
[ req ]
distinguished_name = dn
prompt = no
[ dn ]
[ v3_ca ]
basicConstraints = critical, CA:true
keyUsage = critical, keyCertSign, cRLSign, digitalSignature
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid:always
[ v3_identity ]
basicConstraints = critical, CA:false
keyUsage = critical, digitalSignature, keyAgreement
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid:always
CNF
  echo "$d/openssl.cnf"
}

new_key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -pkeyopt ec_param_enc:named_curve -out "$1" 2>/dev/null; }

make_ca() {  # make_ca NAME CN -> $out/NAME.pem, $out/private/NAME_key.pem
  local name=$1 cn=$2 conf
  conf=$(ca_conf "$name")
  new_key "$out/private/${name}_key.pem"
  openssl req -new -key "$out/private/${name}_key.pem" -subj "/C=DE/O=$org/CN=$cn" -config "$conf" \
    -out "$out/private/$name/ca.csr"
  openssl ca -batch -notext -selfsign -config "$conf" -extensions v3_ca -keyfile "$out/private/${name}_key.pem" \
    -startdate $not_before -enddate $not_after -in "$out/private/$name/ca.csr" -out "$out/$name.pem" 2>/dev/null
}

sign_smime() {  # sign_smime IN.xml OUT.p7s: S/MIME (clear-signed, text) by the permissions CA
  openssl smime -sign -text -in "$1" -out "$2" -signer "$out/permissions_ca.pem" \
    -inkey "$out/private/permissions_ca_key.pem"
}

make_ca identity_ca "Gaze Identity CA"
make_ca permissions_ca "Gaze Permissions CA"

write_governance > "$out/governance.xml"
sign_smime "$out/governance.xml" "$out/governance.p7s"

id_conf="$out/private/identity_ca/openssl.cnf"
for e in "${identities[@]}"; do
  name=${e%%:*} role=${e#*:}
  mkdir -p "$out/$name"
  new_key "$out/$name/key.pem"
  openssl req -new -key "$out/$name/key.pem" -subj "/C=DE/O=$org/CN=$name" -config "$id_conf" -out "$out/private/$name.csr"
  openssl ca -batch -notext -config "$id_conf" -extensions v3_identity -cert "$out/identity_ca.pem" \
    -keyfile "$out/private/identity_ca_key.pem" -startdate $not_before -enddate $not_after \
    -in "$out/private/$name.csr" -out "$out/$name/cert.pem" 2>/dev/null
  # Cyclone compares the grant's subject with the certificate's as sets of
  # KEY=VALUE pairs (order does not matter, spaces do: none here).
  write_permissions "$name" "CN=$name,O=$org,C=DE" "$role" "$xml_not_before" "$xml_not_after" > "$out/$name/permissions.xml"
  sign_smime "$out/$name/permissions.xml" "$out/$name/permissions.p7s"
done
# Everything but the private keys is readable: the services may run as another user.
chmod 755 "$out" "$out"/*/ 2>/dev/null || true
chmod 700 "$out/private"
chmod 644 "$out"/*.pem "$out"/governance.* "$out"/*/cert.pem "$out"/*/permissions.* 2>/dev/null || true
chmod 600 "$out"/*/key.pem

# Check what was made, as a peer will: chain and signatures.
for e in "${identities[@]}"; do
  name=${e%%:*}
  openssl verify -CAfile "$out/identity_ca.pem" "$out/$name/cert.pem" >/dev/null
  openssl smime -verify -text -in "$out/$name/permissions.p7s" -CAfile "$out/permissions_ca.pem" -out /dev/null 2>/dev/null
done
openssl smime -verify -text -in "$out/governance.p7s" -CAfile "$out/permissions_ca.pem" -out /dev/null 2>/dev/null
echo "make-pki.sh: PKI in $out: CAs, governance, identities: $(printf '%s ' "${identities[@]%%:*}")(CA keys in $out/private: keep offline)"
