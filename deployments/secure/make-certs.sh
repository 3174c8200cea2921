#!/bin/sh
# vtpc secure profile — a CA and one certificate per host or robot, with openssl only.
#
#   deployments/secure/make-certs.sh DIR [NAME[=SAN,SAN...]]...
#
# Writes into DIR (created mode 0700):
#   ca.crt, ca.key           the CA (ca.key signs; keep it off the robots)
#   NAME.crt, NAME.key       a certificate whose common name is NAME, signed by the CA
# Every .key is written mode 0600 and never belongs in git (.gitignore: *.key, *.pem).
#
# NAME is the identity that access control matches (router.json5, `cert_common_names`):
# `world`, `viz`, `robotK` (one per robot), or an agent host's name listed in the subject of
# each robot it runs. `=SAN,...` adds the DNS names / IP addresses that clients dial to reach
# a process that listens (the router): they verify it (`verify_name_on_connect`).
# Default names: router=localhost,127.0.0.1 world viz robot0 robot1.
#
# An existing DIR/ca.crt + ca.key is reused, so running it again with a new name (robot7)
# adds that certificate under the same CA; an existing NAME.crt is left as it is.
# DAYS (environment, default 825) is each certificate's validity; the CA's is 10 years.
set -eu

usage() {
    echo "usage: $0 DIR [NAME[=SAN,SAN...]]..." >&2
    exit 2
}
[ $# -ge 1 ] || usage
case "$1" in -*) usage ;; esac
command -v openssl >/dev/null 2>&1 || { echo "$0: openssl is not installed" >&2; exit 2; }

DIR=$1
shift
[ $# -ge 1 ] || set -- router=localhost,127.0.0.1 world viz robot0 robot1
DAYS=${DAYS:-825}

umask 077
mkdir -p "$DIR"
chmod 0700 "$DIR"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# Our own minimal openssl config: the system's openssl.cnf adds nothing to the certificates.
cat >"$TMP/openssl.cnf" <<'END'
[req]
distinguished_name = dn
prompt = no
[dn]
[ca]
basicConstraints = critical, CA:TRUE, pathlen:0
keyUsage = critical, keyCertSign, cRLSign
subjectKeyIdentifier = hash
END

newkey() { # FILE: a fresh P-256 key (PKCS#8 PEM), mode 0600
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1"
    chmod 0600 "$1"
}

serial() { echo "0x$(openssl rand -hex 16)"; }

if [ ! -f "$DIR/ca.crt" ] || [ ! -f "$DIR/ca.key" ]; then
    newkey "$DIR/ca.key"
    openssl req -new -x509 -config "$TMP/openssl.cnf" -extensions ca -key "$DIR/ca.key" \
        -subj "/CN=vtpc-ca" -days 3650 -sha256 -set_serial "$(serial)" -out "$DIR/ca.crt"
    chmod 0644 "$DIR/ca.crt"
    echo "$0: CA $DIR/ca.crt"
fi

for spec in "$@"; do
    name=${spec%%=*}
    sans=
    [ "$spec" = "$name" ] || sans=${spec#*=}
    case "$name" in
        '' | ca | *[!A-Za-z0-9._-]*)
            echo "$0: bad name '$name' (letters, digits, . _ -; not 'ca')" >&2
            exit 2
            ;;
    esac
    if [ -f "$DIR/$name.crt" ]; then
        echo "$0: $DIR/$name.crt exists, kept"
        continue
    fi
    alt="DNS:$name"
    old_ifs=$IFS
    IFS=,
    for s in $sans; do
        case "$s" in
            *:*) alt="$alt,IP:$s" ;;        # IPv6
            *[!0-9.]*) alt="$alt,DNS:$s" ;; # a host name
            *) alt="$alt,IP:$s" ;;          # IPv4
        esac
    done
    IFS=$old_ifs
    newkey "$DIR/$name.key"
    openssl req -new -config "$TMP/openssl.cnf" -key "$DIR/$name.key" -subj "/CN=$name" \
        -out "$TMP/$name.csr"
    cat >"$TMP/$name.ext" <<END
[leaf]
basicConstraints = critical, CA:FALSE
keyUsage = critical, digitalSignature
extendedKeyUsage = serverAuth, clientAuth
subjectAltName = $alt
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid
END
    openssl x509 -req -in "$TMP/$name.csr" -CA "$DIR/ca.crt" -CAkey "$DIR/ca.key" \
        -days "$DAYS" -sha256 -set_serial "$(serial)" \
        -extfile "$TMP/$name.ext" -extensions leaf -out "$DIR/$name.crt" 2>"$TMP/err" ||
        { cat "$TMP/err" >&2; exit 1; }
    chmod 0644 "$DIR/$name.crt"
    echo "$0: $name $DIR/$name.crt ($alt)"
done
