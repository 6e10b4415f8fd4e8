# Scheduled CI workflow (GitHub Actions syntax; copy to .github/workflows/nightly.yml). It needs a
# self-hosted runner that holds the data (../shared/data beside the checkout), the checkpoints and
# the history: the history (benchmarks/) and the run folders (geodesic and eigenpair caches) live
# in a persistent folder outside the workspace, so every night sees the nights before it.
name: nightly-benchmarks
on:
  schedule:
    - cron: "30 2 * * *"
  workflow_dispatch: {}
jobs:
  nightly:
    runs-on: [self-hosted, neuromorph-data]
    timeout-minutes: 90
    env:
      KEEP: /srv/neuromorph-nightly          # persistent: benchmarks/, runs/, checkpoints/
    steps:
      - uses: actions/checkout@v4
      - name: Build
        run: cargo build --release
      - name: Keep the history beside the pipelines
        run: mkdir -p "$KEEP/benchmarks" && ln -sfn "$KEEP/benchmarks" benchmarks
      - name: Benchmarks (exit 3 on a regression fails the job)
        run: |
          RUNS="$KEEP/runs" \
          FAUST_CKPT="$KEEP/checkpoints/faust_cpu.safetensors" \
          SMAL_CKPT="$KEEP/checkpoints/smal_cpu.safetensors" \
          deploy/nightly/nightly.sh
      - name: Reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: nightly-reports
          path: ${{ env.KEEP }}/runs/nightly_*/report/
