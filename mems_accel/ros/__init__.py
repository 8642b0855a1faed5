"""The ROS side: the live node and the message conversion (imports rclpy where needed)."""
