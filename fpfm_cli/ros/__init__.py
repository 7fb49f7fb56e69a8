"""ROS 2 bags (the ``ros`` extra): write a run as a bag, score a recorded bag."""
