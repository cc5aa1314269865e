# csgcheck in GitHub Actions: copy to .github/workflows/csgcheck.yml in your repository.
#
# It renders your scenes with the reference and your renderer (declared in your csgcheck.toml),
# compares them with the baseline you committed (ci/baseline.json), and gives the job
# annotations on the .rt files, a job summary, JUnit XML and the HTML report as an artifact.
# To accept a change of the pictures: run the update step's command locally, look at the
# report, and commit ci/baseline.json with the change (its diff is what the reviewer approves).
name: csgcheck

on: [push, pull_request]

jobs:
  csgcheck:
    runs-on: ubuntu-24.04
    env:
      # where csgcheck comes from: a git URL, a wheel or a folder (whatever `pip install` takes)
      CSGCHECK_SOURCE: "git+https://github.com/YOUR-ORG/csgcheck"
    steps:
      - uses: actions/checkout@v4
      - name: Outside tools (PoCL for the reference; POV-Ray and OpenSCAD only if you compare with them)
        run: sudo apt-get update && sudo apt-get install -y pocl-opencl-icd ocl-icd-libopencl1 povray xvfb xauth openscad
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: csgcheck
        run: pip install "$CSGCHECK_SOURCE"
      - name: Compare with the baseline
        # exit 1: an unexplained flag or a regression (a lost scene, renderer or metric, a new
        # flag, a metric worse than its tolerance); exit 3: a renderer failed to run
        run: csgcheck report scenes/*.rt -o reports --baseline ci/baseline.json --junit reports/junit.xml --jobs 2
      - name: The report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: csgcheck-report
          path: reports/
      # Accepting a new baseline (run locally, then commit ci/baseline.json):
      #   csgcheck report scenes/*.rt -o reports --baseline ci/baseline.json --update-baseline
