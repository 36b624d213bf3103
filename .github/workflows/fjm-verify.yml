# Gate pull requests on the guarantee of every controller in specs/ (docs/ci.md explains it).
#
# Baselines are made here, from the base branch's specs, by the pull request's own fjm-verify,
# with the same --quick settings: the comparison then isolates what the pull request changes in
# the specs, and the two certificates always share a schema. (Downloading certificates stored
# by a workflow on the base branch is the other option; docs/ci.md says why it is not used.)
name: fjm-verify

on:
  pull_request:
  # No `paths:` filter on purpose: a required check that is filtered out stays "pending".

permissions:
  contents: read

concurrency:
  group: fjm-verify-${{ github.event.pull_request.number }}
  cancel-in-progress: true

env:
  # Tolerated relative worsening of d_z, R_z, margins and the worst-case ratio, in percent.
  # A check that held and now fails is a regression whatever this says.
  FJM_MAX_REGRESSION: "0"

jobs:
  verify:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - name: Check out the pull request (merged into its base)
        uses: actions/checkout@v4

      - name: Check out the base branch into base-src/
        uses: actions/checkout@v4
        with:
          ref: ${{ github.event.pull_request.base.sha }}
          path: base-src

      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: pyproject.toml

      - name: Install fjm-verify (the pull request's version)
        run: python -m pip install .

      - name: Verify every spec against the base branch
        shell: bash
        run: |
          set +e -uo pipefail  # keep going after a failing spec; exit with the worst code
          shopt -s nullglob
          mkdir -p base reports
          status=0
          for spec in specs/*.yaml specs/*.yml; do
            file=$(basename "$spec")
            stem="${file%.*}"
            baseline=()
            if [[ -f "base-src/specs/$file" ]]; then
              # The baseline run must not annotate the pull request or write the step summary.
              env -u GITHUB_ACTIONS -u GITHUB_STEP_SUMMARY \
                fjm-verify "base-src/specs/$file" --quick --format json --quiet --out "base/$stem"
              rc=$?
              # 0 and 1 both leave a usable certificate (a baseline may be not certified).
              if [[ $rc -le 1 && -f "base/$stem/certificate.json" ]]; then
                baseline=(--baseline "base/$stem/certificate.json")
              else
                echo "::warning file=$spec,title=no baseline::the base branch's $file did not verify (exit $rc); checked without comparison"
              fi
            else
              echo "::notice file=$spec,title=new spec::$file is new in this pull request; checked without a baseline"
            fi
            echo "::group::fjm-verify $spec"
            fjm-verify "$spec" --quick "${baseline[@]}" \
              --max-regression "$FJM_MAX_REGRESSION" \
              --out "reports/$stem" \
              --junit "reports/$stem/junit.xml" \
              --summary "reports/$stem/summary.md"
            rc=$?
            echo "::endgroup::"
            echo "$spec: exit $rc"
            (( rc > status )) && status=$rc
          done
          for spec in base-src/specs/*.yaml base-src/specs/*.yml; do
            file=$(basename "$spec")
            [[ -f "specs/$file" ]] || echo "::warning title=spec removed::$file is removed by this pull request; it is no longer verified"
          done
          exit "$status"

      - name: Upload reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: fjm-verify-reports-pr${{ github.event.pull_request.number }}
          path: |
            reports/
            base/
          if-no-files-found: warn
          retention-days: 30
