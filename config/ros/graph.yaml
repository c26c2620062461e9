# Default parameters of the node graph (ROS 2 params file; /** applies to every node, /**/name
# to the node of that name in any namespace).
# SI units and radians everywhere. launch.sh passes this file to every node.
/**:
  ros__parameters:
    # the timing (control_rate Hz, substeps RK4 steps per period) is the scenario file's;
    # control_rate / substeps here must agree with it or the nodes refuse to start (0: the
    # scenario's)
    control_rate: 0.0            # Hz (plant, actuators, sensors, controller, recorder, viz bridge)
    substeps: 0                  # RK4 steps per control period
    mode: lockstep               # lockstep (the plant owns /clock) | realtime (plant, actuators,
                                 # sensors, controller)
    scenario_file: config/scenarios/scenario1.yaml
    model_file: config/admire/admire_linear.json
    grid_file: config/admire/admire_linear_grid.json   # the 28 flight conditions (plant, controller)
    key_file: ""                 # the run's key (launch.sh makes one per run, 0600): fault
                                 # lists are signed and every flight message tagged with it
                                 # (flight_tags); a node refuses to start without one...
    allow_unauthenticated: false # ...unless this is true: then it tags nothing and takes
                                 # anything (a node run by hand for a test)
    use_sim_time: false          # the nodes' time is the stamps of the messages they step on
                                 # (lockstep); /clock is the plant's for other ROS tools (set
                                 # use_sim_time there), and no node of the graph pays for it
/**/plant:
  ros__parameters:
    plant: linear                # linear | sixdof
    flight_condition: ""         # a grid point to fly the linear plant at, e.g. M0.6_h5000
                                 # ("": model_file); reported on flight_condition
    aero_schedule_file: config/admire/aero_schedule.json
    autothrottle: false          # 6-DOF: hold the trim speed with the throttle (the 6-DOF PFTC's)
    duration: 20.0               # s of simulated time, then the plant stops
    kick_period: 0.2             # wall s between re-publications while waiting
    progress_file: ""            # file the simulated time is written to (launch.sh's watchdog)
    listeners: 0                 # the nodes that take the telemetry: start when this many
                                 # subscribe to it and, in lockstep, stay at most pace_window
                                 # periods ahead of the slowest (launch.sh: 2, the recorder
                                 # and the viz bridge)
    pace_window: 400             # periods (below the topics' depth of 1,000)
    linger: 0.3                  # wall s it stays up after the run for late subscribers
    wait_for_subscribers: 1      # start when this many subscribe to aero_state (the sensors)
/**/actuators:
  ros__parameters:
    command_timeout: 0.5         # wall s without a command: the watchdog trips (surfaces hold)
    restart_wait: 1.0            # wall s a node joining a flight waits for the plant's surface
                                 # positions to continue from (then: from trim)
    wait_for_fault_list: true    # start only once the injector's fault list has arrived
    lanes: 1                     # lanes voted (launch.sh --lanes; 1: surface_commands, no vote;
                                 # 2, 3: lane<i>/surface_commands, voting.Voter)
    lane_deadline: 0.0           # wall s a period's vote waits for the lanes after the first
                                 # command (0: lockstep 1.0, realtime 0.003)
    lane_latch: 3                # a lane's 3rd vote-out of the flight latches it out (it
                                 # comes back only if no lane is left in the vote; 0: none)
/**/sensors:
  ros__parameters:
    noise_std: [0.0, 0.0, 0.0, 0.0, 0.0]   # rad, rad, rad/s, rad/s, rad/s; each in [0, 1]
    bias: [0.0, 0.0, 0.0, 0.0, 0.0]        # each in [-1, 1]
    delay_steps: 0
    dropout: 0.0                 # 0 in lockstep (simulated time waits for every sample); at
                                 # most 0.5 in realtime
    seed: 0
    lane: 0                      # the lane measured for (launch.sh --lanes; 0: one lane); lane
                                 # i > 1 draws from seed + i - 1
/**/controller:
  ros__parameters:
    gains_file: config/gains/pftc_theorem1.json
    reference_source: scenario   # scenario | topic: the latest reference_command
                                 # (ReferenceCommand, rad from trim, tagged with the run's key;
                                 # pftc-reference sends one)
    lane: 0                      # the lane it is (launch.sh --lanes; 0: one lane); a lane
                                 # joining a flight starts from the voted command (the stages)
    watchdog_timeout: 0.5        # wall s
    restart_wait: 1.0            # wall s a controller joining a flight waits for the surface
                                 # positions to start from (bumpless)
    wait_for_subscribers: 1      # answer period 0 when this many subscribe to surface_commands
                                 # (the actuators)
/**/recorder:
  ros__parameters:
    record_file: reports/run.npz
    overwrite: false             # replace a record_file that holds a recording (refused otherwise)
    label: ROS graph
    aero_schedule_file: ""       # the 6-DOF's (launch.sh --plant sixdof): the metrics end with
                                 # its criteria; "": the linear plant's status line
    respawn_grace: 0.0           # wall s a respawned node's old endpoint may stay (launch.sh
                                 # --respawn: 30); 0: a second publisher counts at once
/**/fault_injector:
  ros__parameters:
    injection_enabled: true      # false: every request is refused
    claim_wait: 5.0              # wall s watching for another injector before serving
    publish_gap: 0.05            # wall s: at most one fault list per gap in a burst
    audit_file: ""               # "" for the node's log; launch.sh puts it in the run's logs
    book_file: ""                # where its book of faults is kept, continued if it exists (a
                                 # restart); launch.sh: fault_book.json in the run's logs
    scenario_file: ""            # the scenario whose faults it holds ("": none); launch.sh
                                 # gives it the run's: the actuators apply only its list
/**/viz_bridge:
  ros__parameters:
    record_file: reports/run.rrd
    overwrite: false             # replace a record_file that holds a recording (refused otherwise)
    spawn: false                 # open a rerun viewer too
    serve: false                 # serve gRPC for a viewer to connect to
    limit: 0.4363323129985824    # rad (25 deg): the surface limit drawn
/**/flightgear_bridge:
  ros__parameters:
    host: 127.0.0.1              # FlightGear's (fgfs --fdm=external --native-fdm=socket,in,60,,5500,udp)
    port: 5500                   # its UDP port
    rate: 60.0                   # packets per second of wall time (30 ... 120)
    latitude: 0.6565736659784948     # rad (37.6189 deg N): the NED origin, at sea level (San
    longitude: -2.1358466721280607   # rad (122.375 deg W)  Francisco airport, in FlightGear's scenery)
    linear_altitude: 3000.0      # m: where the linear plant is shown (its model's trim)
    limit: 0.4363323129985824    # rad (25 deg): the deflection sent as +-1
    packet_log: ""               # a new file of the packets sent (wall and simulated time), "" none
