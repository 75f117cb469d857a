#!/usr/bin/env bash
# Make a test certificate authority and certificates for zenoh's mutual TLS: the router's, with
# the names clients reach it by, and one per user of deploy/zenoh/router.json5 (CN = the user).
# For a lab's trials and for the tests; a lab in production signs with its own CA.
#
#   deploy/tls/make-test-ca.sh [DIR] [ROUTER_NAME...]
#
# DIR defaults to deploy/secrets/tls (git ignores it). The router's certificate is for router,
# localhost, 127.0.0.1 and every ROUTER_NAME (a DNS name, or an IPv4 address). It writes ca.pem
# (and ca.key), router.pem/router.key and <user>.pem/<user>.key; EC P-256 keys, valid 30 days.
# `hrc router --tls-dir DIR` and every client's `--tls-dir DIR` read them by these names.
set -euo pipefail
dir="${1:-$(dirname "$0")/../secrets/tls}"
shift || true
# Every user of the access control (and of `hrc credentials`).
users=(perception tracker intent planner arm-driver clock operator observer console ros2 ros2-control)
days=30

# Every file is made owner-only as it is created (a private key is never readable by others, not
# even for an instant); the certificates are then opened to all.
umask 077
mkdir -p "$dir"
chmod 700 "$dir"
cd "$dir"
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2> /dev/null; }

key ca.key
openssl req -x509 -new -key ca.key -sha256 -days "$days" -subj "/CN=hrc test CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  -out ca.pem 2> /dev/null

san="DNS:router,DNS:localhost,IP:127.0.0.1"
for name in "$@"; do
  if [[ "$name" =~ ^[0-9.]+$ ]]; then san+=",IP:$name"; else san+=",DNS:$name"; fi
done

# sign NAME CN SAN: NAME.key and NAME.pem, signed by the CA.
sign() {
  key "$1.key"
  openssl req -new -key "$1.key" -subj "/CN=$2" -out "$1.csr" 2> /dev/null
  printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=%s\n' "$3" > "$1.ext"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days "$days" -sha256 \
    -extfile "$1.ext" -out "$1.pem" 2> /dev/null
  rm -f "$1.csr" "$1.ext"
}
sign router router "$san"
for user in "${users[@]}"; do
  sign "$user" "$user" "DNS:$user"
done
rm -f ca.srl
# Certificates are public. Every private key stays 0600, the CA's too (keep it, or delete it once the
# certificates are made): a process that reads a key runs as the files' owner (docker-compose.yml:
# HRC_UID and HRC_GID). DIR itself is owner-only.
chmod 644 ./*.pem
chmod 600 ./*.key
echo "test CA and certificates for router (${san}) and ${users[*]} in $(pwd)"
