# Node `player`: a standard ROS 2 parameter file. Every entry is a parameter of the node,
# declared with its range and description in demo_recorder/player.py. These are the defaults;
# give the bag with `--ros-args -p bag:=PATH`.
player:
  ros__parameters:
    bag: ''                     # bag directory or .mcap file to play (required)
    rate: 1.0                   # playback speed factor
    loop: false                 # start again at the end
    start_offset: 0.0           # s after the first message to start from
    topics: []                  # topics to play; empty: all
    clock_hz: 0.0               # publish /clock with the bag time at this rate; 0: off
    wait_for_subscribers: 0.0   # s to wait for every topic to have a subscriber
