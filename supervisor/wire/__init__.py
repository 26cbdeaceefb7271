"""The wire contract: key expressions, JSON and ROS 2 CDR codecs, validation on arrival."""
