# csgcheck in GitHub Actions: copy to .github/workflows/csgcheck.yml in your repository.
#
# It renders your scenes with the reference and your renderer (declared in your csgcheck.toml),
# compares them with the baseline you committed (ci/baseline.json), and gives the job
# annotations on the .rt files (on the flagged primitive's line), a job summary, JUnit XML (as a
# check run and an artifact) and the HTML report as an artifact.
# To accept a change of the pictures: run the update step's command locally, look at the
# report, and commit ci/baseline.json with the change (its diff is what the reviewer approves).
name: csgcheck

on: [push, pull_request]

permissions:
  contents: read
  checks: write # the test-report step publishes the JUnit file as a check run

jobs:
  csgcheck:
    runs-on: ubuntu-24.04
    env:
      # which csgcheck: its repository and a tag or commit (its requirements.txt pins every
      # dependency: the versions its own CI ran)
      CSGCHECK_REPOSITORY: "YOUR-ORG/csgcheck"
      CSGCHECK_REF: "main"
      # the compiled OpenCL kernels (PoCL's builds inside), kept between runs: two scenes at
      # 64x40 took 20.9 s with an empty cache, 7.0 s with a warm one (2 cores)
      CSGCHECK_CACHE: ${{ github.workspace }}/.csgcheck-cache/kernels
    steps:
      - uses: actions/checkout@v4
      - name: csgcheck's source (for its lock file and its kernels' cache key)
        uses: actions/checkout@v4
        with:
          repository: ${{ env.CSGCHECK_REPOSITORY }}
          ref: ${{ env.CSGCHECK_REF }}
          path: .csgcheck
      - name: Outside tools (PoCL for the reference; POV-Ray and OpenSCAD only if you compare with them)
        run: sudo apt-get update && sudo apt-get install -y pocl-opencl-icd ocl-icd-libopencl1 povray xvfb xauth openscad
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip # pip's downloads, keyed on the lock file
          cache-dependency-path: .csgcheck/requirements.txt
      - name: The kernel cache
        uses: actions/cache@v4
        with:
          path: ${{ env.CSGCHECK_CACHE }}
          key: csgcheck-kernels-${{ runner.os }}-${{ hashFiles('.csgcheck/csgcheck/reference_renderer/**') }}
          restore-keys: csgcheck-kernels-${{ runner.os }}-
      - name: csgcheck
        run: |
          pip install -r .csgcheck/requirements.txt
          pip install --no-deps ./.csgcheck
      - name: Compare with the baseline
        # exit 1: an unexplained flag or a regression (a lost scene, renderer or metric, a new
        # flag, a metric worse than its tolerance); exit 3: a renderer failed to run
        run: |
          mkdir -p reports
          csgcheck report scenes/*.rt -o reports --baseline ci/baseline.json --junit reports/junit.xml --jobs 2
      - name: The test report (a check run from the JUnit file)
        # a pull request from a fork gets a read-only token: no check run there (the artifact
        # below still has the JUnit file)
        if: ${{ !cancelled() && (github.event_name != 'pull_request' || !github.event.pull_request.head.repo.fork) }}
        uses: dorny/test-reporter@v1
        with:
          name: csgcheck
          path: reports/junit.xml
          reporter: java-junit
          fail-on-error: false # the comparison step's exit code is the verdict
      - name: The report and the JUnit file
        if: ${{ !cancelled() }}
        uses: actions/upload-artifact@v4
        with:
          name: csgcheck-report
          path: reports/
      # Accepting a new baseline (run locally, then commit ci/baseline.json):
      #   csgcheck report scenes/*.rt -o reports --baseline ci/baseline.json --update-baseline
