"""The ROS side: everything that imports rclpy (the node, play, record) and the message
conversion that both the node and the bag tools use."""
