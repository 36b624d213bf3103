# pre-commit hook (https://pre-commit.com): verify the specs a commit touches, in --quick mode.
# Use it from another repository's .pre-commit-config.yaml; docs/ci.md shows how.
- id: fjm-verify
  name: fjm-verify (quick)
  description: Verify changed controller specs with fjm-verify --quick; fails unless certified.
  entry: fjm-verify --quick --quiet --format json
  language: python
  files: ^specs/.*\.ya?ml$
  pass_filenames: true
  # One verification at a time: each run is CPU-bound and uses every core numpy gives it.
  require_serial: true
  minimum_pre_commit_version: "3.0.0"
