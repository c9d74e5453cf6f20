#!/usr/bin/env bash
# Generates the DDS Security PKI of the gaze controller with openssl: an
# identity CA and a permissions CA (EC P-256 key + self-signed certificate
# each), one identity (key + certificate signed by the identity CA) per
# service, the governance document and one permissions document per
# identity, both signed (S/MIME) by the permissions CA, as Cyclone DDS's
# security plugins expect. An operator's PKI: lifetimes as options, one
# identity renewed or added later without touching the others.
#
#   deploy/security/make-pki.sh OUTDIR [--force] [--org NAME] [--identity NAME:ROLE]... [--ca-days N] [--days N]
#   deploy/security/make-pki.sh OUTDIR renew NAME [--days N] [--not-before WHEN]
#   deploy/security/make-pki.sh OUTDIR add NAME:ROLE [--days N] [--not-before WHEN]
#
#   OUTDIR               created; refused if it already holds a PKI (unless --force)
#   --force              replace an existing PKI in OUTDIR (new keys!)
#   --org NAME           O= of every certificate subject (default: GazeRobot; letters, digits, - _ .)
#   --identity NAME:ROLE one more identity with the permissions of ROLE, e.g.
#                        gaze_controller_2:gaze_controller for a standby controller on another computer
#   --ca-days N          validity of the two CAs from now [days] (default 3650: 10 years)
#   --days N             validity of each identity certificate and its permissions grant
#                        from --not-before [days] (default 365: 1 year)
#   --not-before WHEN    start of an identity's validity, YYYYMMDDHHMMSSZ UTC (default: now);
#                        a test uses it to make an expired or a not-yet-valid certificate
#   renew NAME           a new key, certificate and permissions for identity NAME (same role, same
#                        CAs): nothing else changes, so only NAME's computer needs the new NAME/
#   add NAME:ROLE        a new identity signed by the same CAs (a new application, a standby
#                        controller): the running participants accept it at once (they check it
#                        against the CAs they hold), no restart (docs/SECURITY.md)
#
# Identities made by default (ROLE = NAME): vision_gateway, gaze_controller,
# servo_gateway, gaze_monitor (the four services); application (gaze goals:
# gazectl, gaze::Client); bench (bench/ping and bench/pong only, for
# tests/bench_dds_hop.cpp); intruder (a test identity: valid certificate, may
# only use the harmless topic test/harmless).
#
# OUTDIR afterwards (docs/SECURITY.md says what goes where on the robot):
#   identity_ca.pem  permissions_ca.pem    the two CA certificates (public)
#   governance.xml   governance.p7s        the governance document, plain and signed
#   NAME/cert.pem NAME/key.pem             the identity of NAME (key: mode 600)
#   NAME/permissions.xml NAME/permissions.p7s  NAME/role
#   private/                               the CA keys and openssl's CA database:
#                                          keep offline, never copy to the robot
# The rules themselves are in deploy/security/rules.sh.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=rules.sh
. "$here/rules.sh"

usage() { sed -n '2,42p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "make-pki.sh: $*" >&2; exit 2; }
out="" force=0 org=GazeRobot extra=() ca_days=3650 days=365 not_before_opt="" mode=make target=""
while [ $# -gt 0 ]; do
  case "$1" in
    --force) force=1; shift ;;
    --org) org=$2; shift 2 ;;
    --identity) extra+=("$2"); shift 2 ;;
    --ca-days) ca_days=$2; shift 2 ;;
    --days) days=$2; shift 2 ;;
    --not-before) not_before_opt=$2; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    -*) die "unknown option '$1' (see --help)" ;;
    renew|add) [ -n "$out" ] && [ $mode = make ] && [ $# -ge 2 ] || die "usage: make-pki.sh OUTDIR $1 ${1/renew/NAME}${1/add/NAME:ROLE}"
      mode=$1 target=$2; shift 2 ;;
    *) [ -z "$out" ] || die "one OUTDIR only (got '$out' and '$1')"; out=$1; shift ;;
  esac
done
[ -n "$out" ] || { usage >&2; exit 2; }
[[ "$org" =~ ^[A-Za-z0-9._-]+$ ]] || die "--org: expected letters, digits, '-', '_' or '.', got '$org'"
[[ "$ca_days" =~ ^[0-9]+$ ]] && [ "$ca_days" -ge 1 ] && [ "$ca_days" -le 36500 ] || die "--ca-days: expected 1 to 36500 days, got '$ca_days'"
[[ "$days" =~ ^[0-9]+$ ]] && [ "$days" -ge 1 ] && [ "$days" -le 36500 ] || die "--days: expected 1 to 36500 days, got '$days'"
[ -z "$not_before_opt" ] || [[ "$not_before_opt" =~ ^[0-9]{14}Z$ ]] || die "--not-before: expected YYYYMMDDHHMMSSZ (UTC), got '$not_before_opt'"
command -v openssl >/dev/null || die "openssl not found (apt-get install openssl)"

# Dates: openssl's YYYYMMDDHHMMSSZ for the certificates, ISO for the grants.
now_s=$(date -u +%s)
asn1_of() { date -u -d "@$1" +%Y%m%d%H%M%SZ; }
iso_of() { date -u -d "@$1" +%Y-%m-%dT%H:%M:%S; }
epoch_of_asn1() { local t=$1; date -u -d "${t:0:4}-${t:4:2}-${t:6:2} ${t:8:2}:${t:10:2}:${t:12:2}" +%s; }
id_start_s=$now_s
[ -z "$not_before_opt" ] || id_start_s=$(epoch_of_asn1 "$not_before_opt")
id_end_s=$((id_start_s + days * 86400))
ca_end_s=$((now_s + ca_days * 86400))

sign_smime() {  # sign_smime IN.xml OUT.p7s: S/MIME (clear-signed, text) by the permissions CA
  openssl smime -sign -text -in "$1" -out "$2" -signer "$out/permissions_ca.pem" \
    -inkey "$out/private/permissions_ca_key.pem"
}

# make_identity NAME ROLE: key, certificate (identity CA), permissions (permissions CA)
make_identity() {
  local name=$1 role=$2 id_conf="$out/private/identity_ca/openssl.cnf" tmp
  tmp=$(mktemp -d "$out/private/.new-$name.XXXXXX")
  new_key "$tmp/key.pem"
  openssl req -new -key "$tmp/key.pem" -subj "/C=DE/O=$org/CN=$name" -config "$id_conf" -out "$tmp/req.csr"
  openssl ca -batch -notext -config "$id_conf" -extensions v3_identity -cert "$out/identity_ca.pem" \
    -keyfile "$out/private/identity_ca_key.pem" -startdate "$(asn1_of "$id_start_s")" -enddate "$(asn1_of "$id_end_s")" \
    -in "$tmp/req.csr" -out "$tmp/cert.pem" 2>/dev/null
  # Cyclone compares the grant's subject with the certificate's as sets of
  # KEY=VALUE pairs (order does not matter, spaces do: none here).
  write_permissions "$name" "CN=$name,O=$org,C=DE" "$role" "$(iso_of "$id_start_s")" "$(iso_of "$id_end_s")" > "$tmp/permissions.xml"
  sign_smime "$tmp/permissions.xml" "$tmp/permissions.p7s"
  echo "$role" > "$tmp/role"
  rm -f "$tmp/req.csr"
  # The chain and the signature (dates apart: --not-before may make an expired or future test certificate).
  openssl verify -no_check_time -CAfile "$out/identity_ca.pem" "$tmp/cert.pem" >/dev/null || { rm -rf "$tmp"; die "$name: the new certificate does not verify"; }
  openssl smime -verify -no_check_time -text -in "$tmp/permissions.p7s" -CAfile "$out/permissions_ca.pem" -out /dev/null 2>/dev/null || { rm -rf "$tmp"; die "$name: the new permissions do not verify"; }
  chmod 755 "$tmp"; chmod 644 "$tmp/cert.pem" "$tmp/permissions.xml" "$tmp/permissions.p7s" "$tmp/role"; chmod 600 "$tmp/key.pem"
  # Replaced as a whole (a running service reads its files at start only).
  rm -rf "${out:?}/$name.old"; [ ! -d "$out/$name" ] || mv "$out/$name" "$out/$name.old"
  mv "$tmp" "$out/$name"; rm -rf "${out:?}/$name.old"
}

new_key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -pkeyopt ec_param_enc:named_curve -out "$1" 2>/dev/null; }

if [ $mode != make ]; then
  [ -f "$out/identity_ca.pem" ] && [ -f "$out/private/identity_ca_key.pem" ] || die "$out: no PKI with its CA keys here (make one first: make-pki.sh $out)"
  out=$(cd "$out" && pwd)
  umask 077
  # The organisation and the robot id of the existing PKI (its identity CA's subject, its grants).
  org=$(openssl x509 -noout -subject -nameopt sep_multiline -in "$out/identity_ca.pem" | sed -n 's/^ *O=//p')
  robot=$(sed -n 's:.*<partition>gaze\.\([A-Za-z0-9_-]*\)</partition>.*:\1:p' "$out"/gaze_controller/permissions.xml 2>/dev/null | head -1)
  [ -z "$robot" ] || export GAZE_ROBOT_ID=$robot
  if [ $mode = renew ]; then
    name=$target
    [ -d "$out/$name" ] || die "renew $name: no identity '$name' in $out"
    role=$(cat "$out/$name/role" 2>/dev/null || echo "$name")
    role_known "$role" || die "renew $name: unknown role '$role' (write it into $out/$name/role)"
  else
    name=${target%%:*} role=${target#*:}
    [[ "$target" == *:* && "$name" =~ ^[A-Za-z0-9_-]+$ ]] || die "add: expected NAME:ROLE, got '$target'"
    role_known "$role" || die "add $target: unknown role '$role' (expected one of: $GAZE_ROLES)"
    [ ! -e "$out/$name" ] || die "add $name: '$name' already exists in $out (renew it instead)"
  fi
  make_identity "$name" "$role"
  echo "make-pki.sh: $mode $name (role $role): valid $(iso_of "$id_start_s") to $(iso_of "$id_end_s") UTC; copy $out/$name/ to its computer's GAZE_SECURITY_DIR"
  exit 0
fi

identities=()  # "NAME:ROLE"
for r in vision_gateway gaze_controller servo_gateway gaze_monitor application bench intruder; do identities+=("$r:$r"); done
for e in "${extra[@]}"; do
  name=${e%%:*} role=${e#*:}
  [[ "$e" == *:* && "$name" =~ ^[A-Za-z0-9_-]+$ ]] || die "--identity: expected NAME:ROLE, got '$e'"
  role_known "$role" || die "--identity $e: unknown role '$role' (expected one of: $GAZE_ROLES)"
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

make_ca() {  # make_ca NAME CN -> $out/NAME.pem, $out/private/NAME_key.pem
  local name=$1 cn=$2 conf
  conf=$(ca_conf "$name")
  new_key "$out/private/${name}_key.pem"
  openssl req -new -key "$out/private/${name}_key.pem" -subj "/C=DE/O=$org/CN=$cn" -config "$conf" \
    -out "$out/private/$name/ca.csr"
  openssl ca -batch -notext -selfsign -config "$conf" -extensions v3_ca -keyfile "$out/private/${name}_key.pem" \
    -startdate "$(asn1_of "$now_s")" -enddate "$(asn1_of "$ca_end_s")" -in "$out/private/$name/ca.csr" -out "$out/$name.pem" 2>/dev/null
}

make_ca identity_ca "Gaze Identity CA"
make_ca permissions_ca "Gaze Permissions CA"

write_governance > "$out/governance.xml"
sign_smime "$out/governance.xml" "$out/governance.p7s"

for e in "${identities[@]}"; do make_identity "${e%%:*}" "${e#*:}"; done
# Everything but the private keys is readable: the services may run as another user.
chmod 755 "$out" "$out"/*/ 2>/dev/null || true
chmod 700 "$out/private"
chmod 644 "$out"/*.pem "$out"/governance.* "$out"/*/cert.pem "$out"/*/permissions.* 2>/dev/null || true
chmod 600 "$out"/*/key.pem

# Check what was made, as a peer will: chain and signatures.
for e in "${identities[@]}"; do
  name=${e%%:*}
  openssl verify -no_check_time -CAfile "$out/identity_ca.pem" "$out/$name/cert.pem" >/dev/null
  openssl smime -verify -no_check_time -text -in "$out/$name/permissions.p7s" -CAfile "$out/permissions_ca.pem" -out /dev/null 2>/dev/null
done
openssl smime -verify -text -in "$out/governance.p7s" -CAfile "$out/permissions_ca.pem" -out /dev/null 2>/dev/null
echo "make-pki.sh: PKI in $out: CAs (valid to $(iso_of "$ca_end_s") UTC), governance, identities (valid $(iso_of "$id_start_s") to $(iso_of "$id_end_s") UTC): $(printf '%s ' "${identities[@]%%:*}")(CA keys in $out/private: keep offline)"
