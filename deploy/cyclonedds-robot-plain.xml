<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS 0.10 configuration for the robot network, PLAIN (no DDS
     Security: anyone on the network can read and command the head). Not the
     default: deploy/cyclonedds-robot.xml is the secure one. Every service
     refuses this file unless GAZE_ALLOW_PLAIN_NETWORK=1 (or
     dds.allow_plain_network: true), and then warns every minute and shows
     PLAIN NETWORK in its health state (docs/SECURITY.md, "Secure by default").
     One interface, unicast discovery to the robot's computers (no multicast
     needed, none sent), sized for the joint state every 5 ms (200 Hz,
     dds.joint_state_period_s; the servo loop itself runs at 1 kHz). Parameters come from the
     environment (deploy/gaze.env, read by the systemd units):
       GAZE_NET_IFACE     the robot-network interface of this computer (e.g. eth1)
       GAZE_PEER_VISION   address of the vision computer
       GAZE_PEER_CONTROL  address of the control computer
       GAZE_PEER_SERVO    address of the servo computer
     Example for three computers on 192.168.10.0/24 in deploy/gaze.env. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${GAZE_NET_IFACE}"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>1400B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="${GAZE_PEER_VISION}"/>
        <Peer address="${GAZE_PEER_CONTROL}"/>
        <Peer address="${GAZE_PEER_SERVO}"/>
      </Peers>
    </Discovery>
    <Internal>
      <!-- small control samples: send at once, no batching delay -->
      <LateAckMode>false</LateAckMode>
    </Internal>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
