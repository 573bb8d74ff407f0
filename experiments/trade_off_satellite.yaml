# The lab team's question: how much workspace does moving the mockup satellite buy, for how many
# metres of moving? One obstacle in x and y (yaw held), the floor and a 0.2 m clearance kept.
# experiments/pareto_front.py compares the front found in 150 evaluations with an exhaustive grid.
scene: ../scenes/oos_lab/scene.yaml
search:
  obstacles:
    mockup_satellite: {x: [1.0, 4.5], y: [1.0, 4.0]}
constraints:
  floor: {min: [-0.5, -0.5], max: [6.0, 5.5]}
  clearance: 0.2
objective: {kind: feasible_volume, trade_off: relocation}
optimiser: {budget: 150, seed: 0, workers: 2}
