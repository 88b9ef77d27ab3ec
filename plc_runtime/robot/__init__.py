"""The UR5 kinematic client: model, velocity laws, task, RTDE client."""
