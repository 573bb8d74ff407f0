"""mss: the evaluator of one MSS lab layout (scene, kinematics, URDF, tension, collision, maps)."""
