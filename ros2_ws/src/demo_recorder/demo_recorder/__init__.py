"""Records demonstrations as rosbag2 MCAP bags and replays them."""
