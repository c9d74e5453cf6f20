#!/usr/bin/env bash
# Credentials of two attackers, for the security tests (tests/security_test.cpp)
# and for checking a deployment by hand: what someone who got hold of part
# of the PKI, or who made a look-alike one, could try. Never deploy them.
#
#   deploy/security/make-test-attackers.sh PKI_DIR OUTDIR
#
#   OUTDIR/forged/    the intruder's real certificate and key, with a forged
#                     permissions document (publish and subscribe "*") and the
#                     real governance, both signed by a rogue permissions CA
#                     that the folder names as its PermissionsCA: its own
#                     participant allows everything, its peers must not.
#   OUTDIR/impostor/  "gaze_controller" with a certificate of a rogue identity
#                     CA (same subject as the real one) and the controller's
#                     permissions signed by the rogue permissions CA.
# Both folders are laid out like a PKI of make-pki.sh (GAZE_SECURITY_DIR):
#   GAZE_SECURITY_DIR=OUTDIR/forged GAZE_IDENTITY=intruder
#   GAZE_SECURITY_DIR=OUTDIR/impostor GAZE_IDENTITY=gaze_controller
set -euo pipefail
[ $# -eq 2 ] || { sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
pki=$(cd "$1" && pwd)
[ -f "$pki/governance.xml" ] && [ -f "$pki/intruder/cert.pem" ] || { echo "make-test-attackers.sh: $pki is not a PKI of make-pki.sh" >&2; exit 2; }
out=$2
umask 077
rm -rf "$out/forged" "$out/impostor" "$out/rogue"
mkdir -p "$out/forged/intruder" "$out/impostor/gaze_controller" "$out/rogue"
out=$(cd "$out" && pwd)
org=$(openssl x509 -in "$pki/intruder/cert.pem" -noout -subject -nameopt sep_multiline | sed -n 's/^ *O=//p')

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }
# A rogue CA that looks like the real ones (same subjects).
key "$out/rogue/ca_key.pem"
openssl req -x509 -new -key "$out/rogue/ca_key.pem" -subj "/C=DE/O=$org/CN=Gaze Permissions CA" -days 3650 \
  -addext "basicConstraints=critical,CA:true" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature" \
  -out "$out/rogue/ca.pem" 2>/dev/null
rogue_sign() { openssl smime -sign -text -in "$1" -out "$2" -signer "$out/rogue/ca.pem" -inkey "$out/rogue/ca_key.pem"; }

# forged/: real identity, forged permissions.
cp "$pki/identity_ca.pem" "$out/forged/identity_ca.pem"
cp "$out/rogue/ca.pem" "$out/forged/permissions_ca.pem"
rogue_sign "$pki/governance.xml" "$out/forged/governance.p7s"
cp "$pki/intruder/cert.pem" "$pki/intruder/key.pem" "$out/forged/intruder/"
sed 's#<topic>test/harmless</topic>#<topic>*</topic>#g' "$pki/intruder/permissions.xml" > "$out/forged/intruder/permissions.xml"
grep -q '<topic>\*</topic>' "$out/forged/intruder/permissions.xml"
rogue_sign "$out/forged/intruder/permissions.xml" "$out/forged/intruder/permissions.p7s"

# impostor/: a look-alike gaze_controller from the rogue CA.
cp "$out/rogue/ca.pem" "$out/impostor/identity_ca.pem"
cp "$out/rogue/ca.pem" "$out/impostor/permissions_ca.pem"
rogue_sign "$pki/governance.xml" "$out/impostor/governance.p7s"
key "$out/impostor/gaze_controller/key.pem"
openssl req -new -key "$out/impostor/gaze_controller/key.pem" -subj "/C=DE/O=$org/CN=gaze_controller" \
  -out "$out/rogue/impostor.csr" 2>/dev/null
openssl x509 -req -in "$out/rogue/impostor.csr" -CA "$out/rogue/ca.pem" -CAkey "$out/rogue/ca_key.pem" \
  -set_serial 4242 -days 3650 -extfile <(printf 'basicConstraints=critical,CA:false\nkeyUsage=critical,digitalSignature,keyAgreement\n') \
  -out "$out/impostor/gaze_controller/cert.pem" 2>/dev/null
cp "$pki/gaze_controller/permissions.xml" "$out/impostor/gaze_controller/permissions.xml"
rogue_sign "$out/impostor/gaze_controller/permissions.xml" "$out/impostor/gaze_controller/permissions.p7s"
chmod -R go+rX "$out/forged" "$out/impostor"
echo "make-test-attackers.sh: attackers in $out/forged (intruder) and $out/impostor (gaze_controller)"
