#!/usr/bin/env bash
# A throw-away PostgreSQL cluster for the PostgreSQL test runs, leaving the machine's own clusters
# alone: its data directory, socket and log under DIR, a free port on 127.0.0.1, a superuser
# `skillgraph` with a random password.
#   .ci/postgres.sh start DIR   initialises and starts it; prints its URL (the only line on stdout)
#   .ci/postgres.sh stop DIR    stops it and removes DIR
# initdb refuses to run as root, so as root the server runs as the `postgres` user. The binaries are
# PostgreSQL's newest under /usr/lib/postgresql (Debian's layout; `postgresql` is installed when
# none is there), or those in SKILLGRAPH_PG_BIN.
set -euo pipefail
# Only the URL goes to stdout (the caller captures it); everything else the tools print goes to stderr.
exec 3>&1 1>&2

usage() { echo "usage: $0 start|stop DIR" >&2; exit 2; }
[ $# -eq 2 ] || usage
action="$1"
dir="$2"

# Runs a command as the cluster's owner: `postgres` when this is root, else the caller.
as_owner() {
  if [ "$(id -u)" -eq 0 ]; then
    runuser -u postgres -- "$@"
  else
    "$@"
  fi
}

bin_dir() {
  if [ -n "${SKILLGRAPH_PG_BIN:-}" ]; then
    echo "$SKILLGRAPH_PG_BIN"
    return
  fi
  if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
  fi
  echo "/usr/lib/postgresql/$(ls /usr/lib/postgresql | sort -V | tail -1)/bin"
}

case "$action" in
  start)
    bin="$(bin_dir)"
    mkdir -p "$dir"
    [ "$(id -u)" -ne 0 ] || chown postgres "$dir"
    as_owner test -w "$dir" || { echo "$dir: the server's user cannot write there (nor pass a parent)"; exit 1; }
    password="$(od -An -N16 -tx1 /dev/urandom | tr -d ' \n')"
    port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
    as_owner sh -c 'umask 077 && printf "%s\n" "$1" > "$2"' sh "$password" "$dir/password"
    as_owner "$bin/initdb" --pgdata="$dir/data" --username=skillgraph --pwfile="$dir/password" \
      --auth=scram-sha-256 --encoding=UTF8 --locale=C.UTF-8 >/dev/null
    # The server must not keep the caller's capture of stdout (fd 3) open.
    as_owner "$bin/pg_ctl" --pgdata="$dir/data" --log="$dir/server.log" --wait \
      --options="-c listen_addresses=127.0.0.1 -c port=$port -c unix_socket_directories='$dir'" \
      start >/dev/null 3>&- || { cat "$dir/server.log"; exit 1; }
    echo "postgres://skillgraph:$password@127.0.0.1:$port/postgres" >&3
    ;;
  stop)
    if [ -f "$dir/data/postmaster.pid" ]; then
      as_owner "$(bin_dir)/pg_ctl" --pgdata="$dir/data" --mode=fast --wait stop >/dev/null
    fi
    rm -rf "$dir"
    ;;
  *) usage ;;
esac
