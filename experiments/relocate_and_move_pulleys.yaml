# Both at once: relocate the mockup satellite and move the pulleys along their rails; the grasp
# point on the satellite must stay feasible.
scene: ../scenes/oos_lab/scene.yaml
search:
  obstacles:
    mockup_satellite: {x: [1.0, 4.5], y: [1.0, 4.0], yaw: [-3.1416, 3.1416]}
  pulleys:
    p1: {x: [-0.8, -0.2], y: [-0.8, -0.2], z: [3.3, 3.8]}
    p2: {x: [5.7, 6.3], y: [-0.8, -0.2], z: [3.3, 3.8]}
    p3: {x: [5.7, 6.3], y: [5.2, 5.8], z: [3.3, 3.8]}
    p4: {x: [-0.8, -0.2], y: [5.2, 5.8], z: [3.3, 3.8]}
constraints:
  floor: {min: [-0.5, -0.5], max: [6.0, 5.5]}   # the lab floor between the pulley rails
  clearance: 0.2
  required_feasible:
    - {obstacle: mockup_satellite, offset: [-0.8, 0.0, 2.2]}
objective: {kind: feasible_volume}
optimiser: {method: auto, budget: 200, seed: 0, workers: 2}
