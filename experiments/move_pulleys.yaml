# Move the four ceiling pulleys along plausible rails (0.3 m either way in x and y, 3.3-3.8 m
# high), obstacles where they are; the grasp point on the satellite must stay feasible.
scene: ../scenes/oos_lab/scene.yaml
search:
  pulleys:
    p1: {x: [-0.8, -0.2], y: [-0.8, -0.2], z: [3.3, 3.8]}
    p2: {x: [5.7, 6.3], y: [-0.8, -0.2], z: [3.3, 3.8]}
    p3: {x: [5.7, 6.3], y: [5.2, 5.8], z: [3.3, 3.8]}
    p4: {x: [-0.8, -0.2], y: [5.2, 5.8], z: [3.3, 3.8]}
constraints:
  required_feasible:
    - {obstacle: mockup_satellite, offset: [-0.8, 0.0, 2.2]}
objective: {kind: feasible_volume}
optimiser: {method: auto, budget: 150, seed: 0, workers: 2}
