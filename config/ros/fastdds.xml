<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS's defaults for every writer of the graph (scripts/env.sh points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless it is set already; ROS 2's QoS - reliability,
  history, depth, durability - still comes from the nodes, only what ROS 2 has no QoS for is
  set here).

  heartbeatPeriod: how often a reliable writer tells its readers which samples it holds
  (Fast DDS's default: 3 s). A reader that matches a writer while samples flow holds what
  arrives until a heartbeat lets it place the samples in order: with the default, a lane
  process started beside a 100 Hz flight gets its first states 0.5-6.6 s after it subscribes,
  all at once (docs/node_graph.md, "Lanes"). At 50 ms - the voter's persistence, 5 control
  periods - a hold lasts about that long; the heartbeats are a few bytes per writer and
  matched reader every 50 ms of wall time.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="pftc_graph_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
