"""`fleetsafe demo`: the paper's governor validation, without Gazebo, over real zenoh."""
