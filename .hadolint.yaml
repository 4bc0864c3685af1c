# The Dockerfile lint (.ci/validate-deploy.sh). Debian's package versions are not pinned: a point
# release replaces them, so a pin would break the build rather than keep it reproducible.
ignored:
  - DL3008
