#!/usr/bin/env bash
# Starts the machine's PostgreSQL 15 (installing it from Debian when missing) and creates the test
# role and database when they are missing. Idempotent. Prints the URL the PostgreSQL test runs use.
# Needs root (it runs `su postgres`), as on the build machines.
set -euo pipefail
# Only the URL goes to stdout (the caller captures it); everything else the tools print goes to stderr.
exec 3>&1 1>&2

role="${SKILLGRAPH_PG_ROLE:-skillgraph}"
password="${SKILLGRAPH_PG_PASSWORD:-skillgraph}"
db="${SKILLGRAPH_PG_DB:-skillgraph}"

if ! command -v pg_ctlcluster >/dev/null 2>&1; then
  apt-get update -qq >/dev/null
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
fi
version="$(ls /usr/lib/postgresql | sort -V | tail -1)"
if ! pg_lsclusters -h | awk -v v="$version" '$1 == v && $2 == "main"' | grep -q .; then
  pg_createcluster "$version" main 3>&-
fi
if ! pg_lsclusters -h | awk -v v="$version" '$1 == v && $2 == "main" && $4 == "online"' | grep -q .; then
  pg_ctlcluster "$version" main start 3>&-
fi
for _ in $(seq 1 30); do
  su postgres -c "pg_isready -q" && break
  sleep 1
done

psql_admin() { su postgres -c "psql -v ON_ERROR_STOP=1 -qtAX -c \"$1\""; }
if [ -z "$(psql_admin "SELECT 1 FROM pg_roles WHERE rolname = '$role'")" ]; then
  psql_admin "CREATE ROLE $role LOGIN CREATEDB PASSWORD '$password'"
fi
if [ -z "$(psql_admin "SELECT 1 FROM pg_database WHERE datname = '$db'")" ]; then
  psql_admin "CREATE DATABASE $db OWNER $role"
fi
# Databases left by earlier test runs (each test makes its own, named sgtest_*).
for old in $(psql_admin "SELECT datname FROM pg_database WHERE datname LIKE 'sgtest\_%'"); do
  psql_admin "DROP DATABASE IF EXISTS \\\"$old\\\" WITH (FORCE)" || true
done
echo "postgres://$role:$password@127.0.0.1:5432/$db" >&3
