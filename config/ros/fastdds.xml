<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS's defaults for every writer of the graph (scripts/env.sh points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless it is set already; ROS 2's QoS - reliability,
  history, depth, durability - still comes from the nodes, only what ROS 2 has no QoS for is
  set here).

  heartbeatPeriod: how often a reliable writer tells its readers which samples it holds
  (Fast DDS's default: 3 s). A reader that matches a writer while samples are flowing holds
  what arrives until a heartbeat lets it place the samples in order, so a lane process that
  starts, or starts again, beside a 100 Hz flight was handed its first 1-5 s of states at
  once (100-500 periods, docs/node_graph.md, "Lanes"). At 50 ms - the voter's persistence of
  5 control periods - a hold lasts at most that long; the heartbeats are a few bytes per
  writer and matched reader every 50 ms of wall time.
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
