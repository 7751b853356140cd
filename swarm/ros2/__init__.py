"""ROS 2 over Zenoh, without ROS: rmw_zenoh's wire format (wire)."""
