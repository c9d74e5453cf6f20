<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS 0.10 configuration for one machine: everything stays on the
     loopback interface, no multicast, unicast discovery to 127.0.0.1.
     Every process of this project started on localhost (launcher, tests,
     benchmarks) uses it:  CYCLONEDDS_URI=file://<repo>/deploy/cyclonedds-loopback.xml
     The domain id comes from the service (dds.domain_id or GAZE_DDS_DOMAIN). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <!-- up to 30 participants on this machine (services, standby, tests, tools) -->
      <MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
