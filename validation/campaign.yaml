# The standard validation campaign: every standard trajectory with both parameter sets.
# Run: deltarod validate --campaign validation/campaign.yaml --out validation/latest
runs:
  - trajectory: [gate, line, line-axis]
    params: [paper, paper-identified]
  # a small pick-and-place Delta, about half the paper's lengths (docs/own-robot.md): the standard trajectories
  # placed in its workspace (docs/workspace.md)
  - trajectory: [gate, line, line-axis]
    params: [validation/small-delta.yaml]
