"""Replays of a plan, sim or run folder: the self-contained 3-D page view.html (three.js, inlined) and
replay.mcap (ROS 2 messages). Reads the folder's CSV and summary.json and the task's robot."""
