"""Tools around the cop_balance nodes: bring-up (cop-balance run), the MCAP recorder, bag tools,
replay, reports, the driver check and the studies. Everything here may use what a workstation
has (rosbags, mcap, matplotlib, the simulator); the controller package needs none of it."""
