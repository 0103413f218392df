# The standard validation campaign: every standard trajectory with both parameter sets.
# Run: deltarod validate --campaign validation/campaign.yaml --out validation/latest
runs:
  - trajectory: [gate, line, line-axis]
    params: [paper, paper-identified]
