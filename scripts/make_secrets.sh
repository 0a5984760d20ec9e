#!/usr/bin/env bash
# Make the Zenoh credentials of a compose deployment (compose.yaml, README "Security"):
#   DIR/credentials.txt  the router's dictionary: one user:password line, for the user "team"
#   DIR/team.password    the same password, which every team container reads
# Usage: scripts/make_secrets.sh [DIR]   (default: deploy/secrets; an existing DIR is left as it is)
set -euo pipefail

dir=${1:-$(cd "$(dirname "$0")/.." && pwd)/deploy/secrets}
if [ -e "$dir/credentials.txt" ]; then
    echo "$dir/credentials.txt exists: keeping it"
    exit 0
fi
mkdir -p "$dir"
umask 077
password=$(python3 -c "import secrets; print(secrets.token_urlsafe(24))")
printf 'team:%s\n' "$password" >"$dir/credentials.txt"
printf '%s\n' "$password" >"$dir/team.password"
echo "wrote $dir/credentials.txt and $dir/team.password"
