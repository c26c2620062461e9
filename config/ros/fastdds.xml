<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS's settings for every participant and writer of the graph (scripts/env.sh points
  FASTRTPS_DEFAULT_PROFILES_FILE here unless it is set already; ROS 2's QoS - reliability,
  history, depth, durability - still comes from the nodes, only what ROS 2 has no QoS for is
  set here).

  Transport: UDPv4 on the loopback interface only, discovery by unicast to this machine's
  participants (initial peers 127.0.0.1, no multicast): what ROS_AUTOMATIC_DISCOVERY_RANGE=
  LOCALHOST gives, without the shared-memory transport that that mode adds. A process that
  sends to a shared-memory port it has not used before first checks the port's listeners and,
  if a listener has not woken since the port's last check, sleeps a third of the port's
  health-check timeout (1 s by default, so 0.33 s) before looking again - and it can do so
  while holding a writer's lock, from the thread that matches a new reader. A process joining
  a flight (a lane respawned, a viewer started) then stopped the plant or the actuators for
  0.33-0.36 s in about one join in ten (docs/node_graph.md, "Lanes"). UDP on loopback has no
  such check; the graph's cost of it is in docs/benchmarks.md. For this profile's transport to
  apply, ROS_AUTOMATIC_DISCOVERY_RANGE is SYSTEM_DEFAULT (scripts/env.sh sets it so): under
  LOCALHOST, rmw_fastrtps replaces the transports with its own (shared memory and UDP).

  maxInitialPeersRange: the participants of a domain that discovery reaches on this machine
  (participant ids 0-31; a 3-lane graph with its tools uses about 15).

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
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>pftc_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="pftc_graph_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>pftc_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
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
