# The paper's case: find a better place for the mockup satellite, keeping a point on its
# grasp side feasible so that the arm can still work on it.
scene: ../scenes/oos_lab/scene.yaml
search:
  obstacles:
    mockup_satellite: {x: [1.0, 4.5], y: [1.0, 4.0], yaw: [-3.1416, 3.1416]}
constraints:
  floor: {min: [-0.5, -0.5], max: [6.0, 5.5]}   # the lab floor between the pulley rails
  clearance: 0.2
  required_feasible:
    - {obstacle: mockup_satellite, offset: [-0.8, 0.0, 2.2]}
objective: {kind: feasible_volume}
optimiser: {method: auto, budget: 150, seed: 0, workers: 2}
