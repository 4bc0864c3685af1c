#!/usr/bin/env bash
# Validates the deployment files without a Docker engine or a cluster: deploy/compose.yaml against
# the Compose specification's schema, deploy/k8s/*.yaml against the Kubernetes API schemas (strict:
# unknown fields are errors), and the Dockerfile with hadolint (its rules: .hadolint.yaml).
set -euo pipefail
cd "$(dirname "$0")/.."

venv=.ci/deploy-venv
.ci/venv.sh "$venv" .ci/deploy-requirements.txt
"$venv/bin/check-jsonschema" --builtin-schema vendor.compose-spec deploy/compose.yaml
"$venv/bin/kubernetes-validate" --kubernetes-version 1.30.0 --strict --no-warn deploy/k8s/*.yaml
"$venv/bin/hadolint" Dockerfile
